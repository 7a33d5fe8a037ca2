include(Catch)

add_library(optix_test_main OBJECT test_main.cpp)
target_link_libraries(optix_test_main PUBLIC Catch2::Catch2)

# optix_add_test(NAME SOURCES... LIBS ...): one Catch2 executable, its cases registered with CTest.
function(optix_add_test name)
  cmake_parse_arguments(ARG "" "" "SOURCES;LIBS" ${ARGN})
  add_executable(${name} ${ARG_SOURCES} $<TARGET_OBJECTS:optix_test_main>)
  target_link_libraries(${name} PRIVATE Catch2::Catch2 ${ARG_LIBS})
  target_compile_definitions(${name} PRIVATE OPTIX_TESTDATA_DIR="${PROJECT_SOURCE_DIR}/testdata")
  optix_set_warnings(${name})
  catch_discover_tests(${name} TEST_PREFIX "${name}:" PROPERTIES TIMEOUT 600)
endfunction()

optix_add_test(test_types SOURCES test_types.cpp LIBS optix_core)
# bench/leg_drift.hpp (header-only, bench_drift's leg drift measure).
optix_add_test(test_leg_drift SOURCES test_leg_drift.cpp LIBS optix_core)
target_include_directories(test_leg_drift PRIVATE ${PROJECT_SOURCE_DIR}/bench)
optix_add_test(test_sim_renderer SOURCES test_sim_renderer.cpp LIBS optix_sim)
optix_add_test(test_sim_texture SOURCES test_sim_texture.cpp LIBS optix_sim)
optix_add_test(test_sim_trajectory SOURCES test_sim_trajectory.cpp LIBS optix_sim)
optix_add_test(test_sim_disturbances SOURCES test_sim_disturbances.cpp LIBS optix_sim)
optix_add_test(test_sim_sequence SOURCES test_sim_sequence.cpp LIBS optix_sim)
if(TARGET optix-sim)
  target_compile_definitions(test_sim_sequence PRIVATE OPTIX_SIM_EXE="$<TARGET_FILE:optix-sim>")
  add_dependencies(test_sim_sequence optix-sim)
endif()
optix_add_test(test_trajectory_metrics SOURCES test_trajectory_metrics.cpp LIBS optix_core)
optix_add_test(test_trajectory_io SOURCES test_trajectory_io.cpp LIBS optix_core)
optix_add_test(test_optotrak SOURCES test_optotrak.cpp LIBS optix_core)
if(TARGET optix-eval)
  optix_add_test(test_optix_eval SOURCES test_optix_eval.cpp LIBS nlohmann_json::nlohmann_json)
  target_compile_definitions(test_optix_eval PRIVATE OPTIX_EVAL_EXE="$<TARGET_FILE:optix-eval>")
  add_dependencies(test_optix_eval optix-eval)
endif()
optix_add_test(test_pose_accumulator SOURCES test_pose_accumulator.cpp LIBS optix_core)
optix_add_test(test_calibration_file SOURCES test_calibration_file.cpp LIBS optix)
optix_add_test(test_atomic_file SOURCES test_atomic_file.cpp LIBS optix_core)
optix_add_test(test_camera SOURCES test_camera.cpp LIBS optix)
optix_add_test(test_rectifier SOURCES test_rectifier.cpp LIBS optix)

# Installs this build into a temporary prefix and builds examples/ against it (CMake package and pkg-config).
add_test(NAME install_test
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/install_test.sh ${PROJECT_BINARY_DIR} ${PROJECT_SOURCE_DIR} ${CMAKE_COMMAND})
set_tests_properties(install_test PROPERTIES TIMEOUT 900 LABELS "install;nosan")
optix_add_test(test_guidance SOURCES test_guidance.cpp LIBS optix_core)
optix_add_test(test_pose_graph SOURCES test_pose_graph.cpp LIBS optix)
optix_add_test(test_points_file SOURCES test_points_file.cpp LIBS optix)
optix_add_test(test_keyframe_map SOURCES test_keyframe_map.cpp LIBS optix)
optix_add_test(test_frame_tracker SOURCES test_frame_tracker.cpp LIBS optix optix_sim)
# Steady-state tracking allocates nothing (counting allocator; issue 8).
optix_add_test(test_hot_path_alloc SOURCES test_hot_path_alloc.cpp LIBS optix optix_sim)
# PrepareHalf (second thread) + TrackHalf equal Track bit for bit (issue 8 pipeline).
optix_add_test(test_prepared_frame SOURCES test_prepared_frame.cpp LIBS optix optix_sim)
optix_add_test(test_deferred_keyframe SOURCES test_deferred_keyframe.cpp LIBS optix optix_sim)
optix_add_test(test_feature_level SOURCES test_feature_level.cpp LIBS optix optix_sim)
optix_add_test(test_floor_scale_estimator SOURCES test_floor_scale_estimator.cpp LIBS optix)
target_include_directories(test_floor_scale_estimator PRIVATE ${PROJECT_SOURCE_DIR}/liboptix/src)
optix_add_test(test_keyframe_tilt SOURCES test_keyframe_tilt.cpp LIBS optix)
target_include_directories(test_keyframe_tilt PRIVATE ${PROJECT_SOURCE_DIR}/liboptix/src)
optix_add_test(test_relative_tilt_noise SOURCES test_relative_tilt_noise.cpp LIBS optix)
target_include_directories(test_relative_tilt_noise PRIVATE ${PROJECT_SOURCE_DIR}/liboptix/src)
optix_add_test(test_events SOURCES test_events.cpp LIBS optix)
optix_add_test(test_frame_source SOURCES test_frame_source.cpp LIBS optix_capture)
optix_add_test(test_loop_closer SOURCES test_loop_closer.cpp LIBS optix)
optix_add_test(test_tracker_facade SOURCES test_tracker_facade.cpp LIBS optix optix_sim)
# A frame reported ok never carries a wrong motion (issue 9): disturbed, seeded sequences at three sizes.
optix_add_test(test_tracker_safety SOURCES test_tracker_safety.cpp LIBS optix optix_sim)
# A drape appearing mid-motion: the direct path's floor-distance step check (issue 9's rule).
optix_add_test(test_tracker_drape_onset SOURCES test_tracker_drape_onset.cpp LIBS optix optix_sim)
# A switch frame whose wobble changed beyond the correction limit, with the per-frame relative tilt (issue 4).
optix_add_test(test_tracker_relative_tilt SOURCES test_tracker_relative_tilt.cpp LIBS optix optix_sim)
optix_add_test(test_switch_check SOURCES test_switch_check.cpp LIBS optix optix_sim)
# Content fixed in the image (drape, sheet, hot spots) masked out of the tracker (issue 4).
optix_add_test(test_static_region_mask SOURCES test_static_region_mask.cpp LIBS optix optix_sim)
target_include_directories(test_static_region_mask PRIVATE ${PROJECT_SOURCE_DIR}/liboptix/src)
optix_add_test(test_photometric_dense_view SOURCES test_photometric_dense_view.cpp LIBS optix)
target_include_directories(test_photometric_dense_view PRIVATE ${PROJECT_SOURCE_DIR}/liboptix/src)
optix_add_test(test_photometric_saturation SOURCES test_photometric_saturation.cpp LIBS optix)
target_include_directories(test_photometric_saturation PRIVATE ${PROJECT_SOURCE_DIR}/liboptix/src)
# Level-1 alignment free of the sub-pixel phase bias (issue 4: direct-frame scale lag).
optix_add_test(test_level1_phase_bias SOURCES test_level1_phase_bias.cpp LIBS optix)
target_include_directories(test_level1_phase_bias PRIVATE ${PROJECT_SOURCE_DIR}/liboptix/src)
# The direct frame's warp check on a lattice of blocks (issue 8): same decisions as on every block.
optix_add_test(test_warp_check_subsample SOURCES test_warp_check_subsample.cpp LIBS optix)
target_include_directories(test_warp_check_subsample PRIVATE ${PROJECT_SOURCE_DIR}/liboptix/src)
optix_add_test(test_remap_linear SOURCES test_remap_linear.cpp LIBS optix)
target_include_directories(test_remap_linear PRIVATE ${PROJECT_SOURCE_DIR}/liboptix/src)
optix_add_test(test_corner_subpix SOURCES test_corner_subpix.cpp LIBS optix optix_sim)
target_include_directories(test_corner_subpix PRIVATE ${PROJECT_SOURCE_DIR}/liboptix/src)
optix_add_test(test_hamming_match SOURCES test_hamming_match.cpp LIBS optix)
target_include_directories(test_hamming_match PRIVATE ${PROJECT_SOURCE_DIR}/liboptix/src)
# bench/update_results.sh's splice logic on fake benchmark output (bash + coreutils only).
add_test(NAME test_update_results COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/test_update_results.sh ${PROJECT_SOURCE_DIR})
set_tests_properties(test_update_results PROPERTIES TIMEOUT 300 LABELS bench)

# The C API from a C99 program (the scene is rendered by a small C++ helper), and a compile-only C90 check of
# optix_c.h.
add_executable(test_c_api test_c_api.c c_api_test_scene.cpp)
set_target_properties(test_c_api PROPERTIES C_STANDARD 99 C_STANDARD_REQUIRED ON C_EXTENSIONS OFF)
target_link_libraries(test_c_api PRIVATE optix optix_sim)
optix_set_warnings(test_c_api)
add_test(NAME test_c_api COMMAND test_c_api)
set_tests_properties(test_c_api PROPERTIES TIMEOUT 600)
add_library(test_c_api_c89 OBJECT test_c_api_c89.c)
set_target_properties(test_c_api_c89 PROPERTIES C_STANDARD 90 C_STANDARD_REQUIRED ON C_EXTENSIONS OFF)
target_include_directories(test_c_api_c89 PRIVATE $<TARGET_PROPERTY:optix_core,INTERFACE_INCLUDE_DIRECTORIES>)
optix_set_warnings(test_c_api_c89)
optix_add_test(test_calibrator SOURCES test_calibrator.cpp LIBS optix optix_sim)
if(TARGET optix-calibrate)
  optix_add_test(test_optix_calibrate SOURCES test_optix_calibrate.cpp LIBS optix optix_sim)
  target_compile_definitions(test_optix_calibrate PRIVATE OPTIX_CALIBRATE_EXE="$<TARGET_FILE:optix-calibrate>")
  add_dependencies(test_optix_calibrate optix-calibrate)
endif()
if(TARGET optix-track)
  optix_add_test(test_optix_track SOURCES test_optix_track.cpp LIBS optix optix_sim nlohmann_json::nlohmann_json)
  target_compile_definitions(test_optix_track PRIVATE OPTIX_TRACK_EXE="$<TARGET_FILE:optix-track>")
  add_dependencies(test_optix_track optix-track)
endif()
optix_add_test(test_loop_closer_sim SOURCES test_loop_closer_sim.cpp LIBS optix optix_sim)

# Reliability (docs/reliability.md): kill -9 during points-file writes, slow stdout consumer, bad-input audit.
optix_add_test(test_reliability_kill SOURCES test_reliability_kill.cpp LIBS optix)
optix_add_test(test_reliability_slow_consumer
               SOURCES test_reliability_slow_consumer.cpp ${PROJECT_SOURCE_DIR}/tools/optix-track/output_writer.cpp
               LIBS optix)
target_include_directories(test_reliability_slow_consumer PRIVATE ${PROJECT_SOURCE_DIR}/tools/optix-track)
if(TARGET optix-track AND TARGET optix-sim AND TARGET optix-eval AND TARGET optix-calibrate)
  find_program(OPTIX_FFMPEG ffmpeg)
  if(OPTIX_FFMPEG)
    add_test(NAME test_reliability_tools
             COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/test_reliability_tools.sh $<TARGET_FILE:optix-track>
                     $<TARGET_FILE:optix-sim> $<TARGET_FILE:optix-eval> $<TARGET_FILE:optix-calibrate>)
    set_tests_properties(test_reliability_tools PROPERTIES TIMEOUT 900 LABELS reliability)
  endif()
endif()

# Live capture over GigE Vision on 127.0.0.1 (docs/reliability.md, README): Aravis's stock simulator
# arv-fake-gv-camera-0.8 (package aravis-tools) and optix_test_gige_camera, the same camera engine fed with
# rendered floor frames. One GigE camera at a time can use 127.0.0.1 (UDP port 3956): RESOURCE_LOCK here, a lock
# file across build trees in the test.
if(TARGET optix-track AND OPTIX_WITH_ARAVIS)
  add_executable(optix_test_gige_camera gige_test_camera.cpp)
  target_link_libraries(optix_test_gige_camera PRIVATE optix optix_sim PkgConfig::ARAVIS)
  optix_set_warnings(optix_test_gige_camera)
  find_program(OPTIX_ARV_FAKE_GV_CAMERA_EXE arv-fake-gv-camera-0.8)
  set(optix_arv_fake_gv_camera "")
  if(OPTIX_ARV_FAKE_GV_CAMERA_EXE)
    set(optix_arv_fake_gv_camera "${OPTIX_ARV_FAKE_GV_CAMERA_EXE}")
  endif()
  add_executable(test_gige_camera test_gige_camera.cpp $<TARGET_OBJECTS:optix_test_main>)
  target_link_libraries(test_gige_camera PRIVATE Catch2::Catch2 optix_capture optix_sim nlohmann_json::nlohmann_json)
  target_compile_definitions(test_gige_camera PRIVATE OPTIX_TRACK_EXE="$<TARGET_FILE:optix-track>"
                             OPTIX_TEST_GIGE_CAMERA_EXE="$<TARGET_FILE:optix_test_gige_camera>"
                             OPTIX_ARV_FAKE_GV_CAMERA="${optix_arv_fake_gv_camera}")
  add_dependencies(test_gige_camera optix-track optix_test_gige_camera)
  optix_set_warnings(test_gige_camera)
  catch_discover_tests(test_gige_camera TEST_PREFIX "test_gige_camera:"
                       PROPERTIES TIMEOUT 300 RESOURCE_LOCK gige_loopback LABELS gige)
endif()
