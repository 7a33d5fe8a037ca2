# The link line is the layering:
#   optix_core    SE(2), PoseAccumulator, trajectory metrics          (Eigen only)
#   optix         camera, calibration, tracking, loop closure, facade   (optix_core, OpenCV, json; Ceres PRIVATE)
#   optix_sim     floor simulator                                       (optix, OpenCV)
#   optix_capture frame sources: files, V4L2, Aravis                    (optix; Aravis PRIVATE)

# optix/version.hpp: OPTIX_VERSION_* macros from project(VERSION), generated into the build tree and installed.
set(OPTIX_GENERATED_INCLUDE_DIR ${PROJECT_BINARY_DIR}/generated/include)
configure_file(${PROJECT_SOURCE_DIR}/cmake/version.hpp.in ${OPTIX_GENERATED_INCLUDE_DIR}/optix/version.hpp @ONLY)

add_library(optix_core STATIC
  src/version.cpp
  src/pose_accumulator.cpp
  src/atomic_file.cpp
  src/trajectory_metrics.cpp
  src/trajectory_io.cpp
  src/events.cpp
  src/optotrak.cpp
  src/guidance.cpp
)
add_library(optix::optix_core ALIAS optix_core)
target_include_directories(optix_core PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<BUILD_INTERFACE:${OPTIX_GENERATED_INCLUDE_DIR}>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(optix_core PUBLIC Eigen3::Eigen)
target_compile_features(optix_core PUBLIC cxx_std_17)
optix_set_warnings(optix_core)

add_library(optix STATIC
  src/camera.cpp
  src/rectifier.cpp
  src/features.cpp
  src/frame_tracker.cpp
  src/detail/photometric_aligner.cpp
  src/detail/planar_motion.cpp
  src/detail/floor_scale_estimator.cpp
  src/detail/static_region_mask.cpp
  src/detail/alignment_checks.cpp
  src/detail/binomial5.cpp
  src/detail/remap_linear.cpp
  src/detail/corner_subpix.cpp
  src/detail/hamming_match.cpp
  src/detail/keyframe_tilt.cpp
  src/calibration_file.cpp
  src/image_file.cpp
  src/calibrator_common.cpp
  src/calibrator_intrinsics.cpp
  src/calibrator_scale.cpp
  src/calibrator_floor.cpp
  src/calibrator_lines.cpp
  src/detail/mini_yaml.cpp
  src/frame_source.cpp
  src/frame_mailbox.cpp
  src/tracker.cpp
  src/detail/base64.cpp
  src/pose_graph.cpp
  src/keyframe_map.cpp
  src/points_file.cpp
  src/loop_closer.cpp
  src/optix_c.cpp
)
add_library(optix::optix ALIAS optix)
target_include_directories(optix PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>
  PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
target_link_libraries(optix
  PUBLIC optix_core ${OpenCV_LIBS} Threads::Threads
  PRIVATE nlohmann_json::nlohmann_json Ceres::ceres)
target_compile_features(optix PUBLIC cxx_std_17)
optix_set_warnings(optix)

add_subdirectory(sim)
add_subdirectory(capture)
