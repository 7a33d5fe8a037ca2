# libFuzzer targets (clang only; configure with -DOPTIX_BUILD_FUZZERS=ON, see scripts/fuzz.sh).
# The whole build then carries -fsanitize=fuzzer-no-link,address,undefined (set by scripts/fuzz.sh).
foreach(target calibration points_file events trajectory)
  add_executable(fuzz_${target} fuzz_${target}.cpp)
  target_link_libraries(fuzz_${target} PRIVATE optix)
  target_link_options(fuzz_${target} PRIVATE -fsanitize=fuzzer)
  optix_set_warnings(fuzz_${target})
endforeach()
