# Benchmarks: executables that print tables of measured figures (never timed tests).
add_executable(bench_relocalization bench_relocalization.cpp)
target_link_libraries(bench_relocalization PRIVATE optix)
optix_set_warnings(bench_relocalization)

# FrameTracker drift table, optix against thesis mode, on the in-memory simulator suite (README "Accuracy").
add_executable(bench_drift bench_drift.cpp)
target_link_libraries(bench_drift PRIVATE optix optix_sim)
optix_set_warnings(bench_drift)
