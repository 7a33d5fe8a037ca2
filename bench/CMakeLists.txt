# Benchmarks: executables that print tables of measured figures (never timed tests).
add_executable(bench_relocalization bench_relocalization.cpp)
target_link_libraries(bench_relocalization PRIVATE optix)
optix_set_warnings(bench_relocalization)
