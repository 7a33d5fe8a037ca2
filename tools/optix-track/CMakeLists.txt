# optix-track: the tracking tool (issue optix-track). Thin main (CLI11) over RunTrack().
add_executable(optix-track
  main.cpp
  track_app.cpp
  output_writer.cpp
  guidance_view.cpp
)
target_link_libraries(optix-track PRIVATE optix optix_capture CLI11::CLI11 nlohmann_json::nlohmann_json
                      Threads::Threads)
target_compile_definitions(optix-track PRIVATE OPTIX_TRACK_VERSION="${PROJECT_VERSION}")
optix_set_warnings(optix-track)
install(TARGETS optix-track RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
