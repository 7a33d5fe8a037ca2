# optix-calibrate: intrinsics, floor scale/tilt and the straight-line check (issue "Calibrator and optix-calibrate").
add_executable(optix-calibrate main.cpp)
target_link_libraries(optix-calibrate PRIVATE optix CLI11::CLI11)
target_compile_definitions(optix-calibrate PRIVATE OPTIX_CALIBRATE_VERSION="${PROJECT_VERSION}")
optix_set_warnings(optix-calibrate)
install(TARGETS optix-calibrate RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
