# optix_sim: the floor simulator (issue "Floor simulator"): floor textures, the camera renderer, disturbances,
# trajectories and the sequence writer behind optix-sim. Depends on optix (FloorCamera, calibration files) and
# OpenCV only.
add_library(optix_sim STATIC
  floor_texture.cpp
  renderer.cpp
  disturbances.cpp
  trajectory.cpp
  sequence_writer.cpp
  calibration_scenes.cpp
)
add_library(optix::optix_sim ALIAS optix_sim)
target_include_directories(optix_sim PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/../include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(optix_sim PUBLIC optix ${OpenCV_LIBS} PRIVATE nlohmann_json::nlohmann_json)
target_compile_features(optix_sim PUBLIC cxx_std_17)
optix_set_warnings(optix_sim)
