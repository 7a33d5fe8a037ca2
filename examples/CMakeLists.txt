# OPTIX examples: a standalone project built against the *installed* package, as a user would:
#   cmake -S examples -B build-examples -DCMAKE_PREFIX_PATH=<install prefix> && cmake --build build-examples
cmake_minimum_required(VERSION 3.25)
project(optix_examples LANGUAGES C CXX)

find_package(optix REQUIRED)

# optix_example(<name> [libraries...]): builds <name>.cpp against optix::optix plus the given libraries.
function(optix_example name)
  add_executable(${name} ${name}.cpp)
  target_link_libraries(${name} PRIVATE optix::optix ${ARGN})
  target_compile_features(${name} PRIVATE cxx_std_17)
  target_compile_options(${name} PRIVATE -Wall -Wextra -Wpedantic)
endfunction()

# One line per example.
optix_example(calibration_info)
optix_example(track_file optix::optix_capture)
optix_example(guidance_loop optix::optix_capture)
optix_example(custom_source)
if(TARGET optix::optix_sim)
  optix_example(make_demo_frames optix::optix_sim)
endif()
# The C API from C99 (optix_c.h); the C++ libraries are linked with the C++ driver automatically.
add_executable(c_api_demo c_api_demo.c)
target_link_libraries(c_api_demo PRIVATE optix::optix)
set_target_properties(c_api_demo PROPERTIES C_STANDARD 99 C_STANDARD_REQUIRED ON)
target_compile_options(c_api_demo PRIVATE -Wall -Wextra -Wpedantic)
