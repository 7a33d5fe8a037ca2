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
optix_add_test(test_sim_renderer SOURCES test_sim_renderer.cpp LIBS optix_sim)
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
set_tests_properties(install_test PROPERTIES TIMEOUT 900 LABELS install)
optix_add_test(test_guidance SOURCES test_guidance.cpp LIBS optix_core)
optix_add_test(test_pose_graph SOURCES test_pose_graph.cpp LIBS optix)
optix_add_test(test_points_file SOURCES test_points_file.cpp LIBS optix)
optix_add_test(test_keyframe_map SOURCES test_keyframe_map.cpp LIBS optix)
optix_add_test(test_events SOURCES test_events.cpp LIBS optix)
optix_add_test(test_frame_source SOURCES test_frame_source.cpp LIBS optix_capture)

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
