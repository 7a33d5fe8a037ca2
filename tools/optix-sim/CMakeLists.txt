# optix-sim: the floor simulator's command line (issue "Floor simulator"). Thin main over WriteSequence().
add_executable(optix-sim main.cpp)
target_link_libraries(optix-sim PRIVATE optix_sim CLI11::CLI11)
target_compile_definitions(optix-sim PRIVATE OPTIX_SIM_VERSION="${PROJECT_VERSION}")
optix_set_warnings(optix-sim)
install(TARGETS optix-sim RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
