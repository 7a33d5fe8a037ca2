# OPTIX examples: a standalone project built against the *installed* package, as a user would:
#   cmake -S examples -B build-examples -DCMAKE_PREFIX_PATH=<install prefix> && cmake --build build-examples
cmake_minimum_required(VERSION 3.25)
project(optix_examples LANGUAGES CXX)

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
