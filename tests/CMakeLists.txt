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
optix_add_test(test_trajectory_metrics SOURCES test_trajectory_metrics.cpp LIBS optix_core)
optix_add_test(test_trajectory_io SOURCES test_trajectory_io.cpp LIBS optix_core)
optix_add_test(test_optotrak SOURCES test_optotrak.cpp LIBS optix_core)
optix_add_test(test_pose_accumulator SOURCES test_pose_accumulator.cpp LIBS optix_core)
optix_add_test(test_calibration_file SOURCES test_calibration_file.cpp LIBS optix)
optix_add_test(test_atomic_file SOURCES test_atomic_file.cpp LIBS optix_core)
optix_add_test(test_camera SOURCES test_camera.cpp LIBS optix)
optix_add_test(test_rectifier SOURCES test_rectifier.cpp LIBS optix)
