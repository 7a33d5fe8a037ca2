# optix-eval: trajectory accuracy against ground truth (issue optix-eval). Thin main (CLI11) over RunEval().
add_library(optix_eval_app STATIC
  eval_app.cpp
  report.cpp
  svg_plot.cpp
)
target_include_directories(optix_eval_app PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(optix_eval_app PUBLIC optix_core nlohmann_json::nlohmann_json)
optix_set_warnings(optix_eval_app)

add_executable(optix-eval main.cpp)
target_link_libraries(optix-eval PRIVATE optix_eval_app CLI11::CLI11)
target_compile_definitions(optix-eval PRIVATE OPTIX_EVAL_VERSION="${PROJECT_VERSION}")
optix_set_warnings(optix-eval)
install(TARGETS optix-eval RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
