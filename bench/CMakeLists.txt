# Benchmarks: executables that print tables of measured figures (never timed tests).
add_executable(bench_relocalization bench_relocalization.cpp)
target_link_libraries(bench_relocalization PRIVATE optix)
optix_set_warnings(bench_relocalization)

# FrameTracker drift table, optix against thesis mode, on the in-memory simulator suite (README "Accuracy").
add_executable(bench_drift bench_drift.cpp)
target_link_libraries(bench_drift PRIVATE optix optix_sim)
optix_set_warnings(bench_drift)
# Feature pipelines ORB / BRISK / AKAZE x brute force / FLANN-LSH, frame to frame (thesis 2.3.2.2, 3.2.3-3.2.4).
add_executable(bench_features bench_features.cpp)
target_link_libraries(bench_features PRIVATE optix optix_sim)
optix_set_warnings(bench_features)
add_executable(bench_calibration bench_calibration.cpp)
target_link_libraries(bench_calibration PRIVATE optix optix_sim)
optix_set_warnings(bench_calibration)

# Simulator render speed: ms per 1288x964 frame on one core (README "Simulator").
add_executable(bench_render bench_render.cpp)
target_link_libraries(bench_render PRIVATE optix_sim)
optix_set_warnings(bench_render)

# Soak: memory and per-frame time over many simulated frames (docs/reliability.md); bench_soak --frames N.
add_executable(bench_soak bench_soak.cpp)
target_link_libraries(bench_soak PRIVATE optix optix_sim)
optix_set_warnings(bench_soak)

# LoopCloser per-frame cost by frame kind at 1288x964 and 644x482, pose-graph solve and map bytes against map size.
add_executable(bench_loop_closer bench_loop_closer.cpp)
target_link_libraries(bench_loop_closer PRIVATE optix optix_sim)
optix_set_warnings(bench_loop_closer)

# Speed benchmark (bench_speed.cpp): both tracker modes, both sizes, single thread and pipelined (README "Speed").
add_executable(bench_speed bench_speed.cpp)
target_link_libraries(bench_speed PRIVATE optix optix_sim Threads::Threads)
optix_set_warnings(bench_speed)
