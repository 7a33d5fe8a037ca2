#!/usr/bin/env bash
# The test command: installs missing Debian packages (as root), builds incrementally with warnings as errors,
# and runs the whole test suite with ctest. Exit code: 0 when everything passed, non-zero otherwise.
# Extra arguments go to ctest (e.g. scripts/test.sh -R calibration).
#
# scripts/test.sh --sanitize (or OPTIX_SANITIZE=1): the same suite built in build-asan with AddressSanitizer
# (LeakSanitizer on) + UndefinedBehaviorSanitizer; any finding aborts the test that hit it, so the test fails.
# Kept cheap for CI: -O2 -g1 (the suite's time is in our own pixel loops, Eigen and the simulator, instrumented;
# -fno-omit-frame-pointer keeps the stack traces), no benchmarks, no fuzzers. Tests labelled "nosan" are left
# out of this pass (they run in the plain pass): install_test (installs the library and builds examples/ against
# it: a packaging check with no code of ours to sanitize beyond what the suite already runs).
set -euo pipefail
ctest_extra=()
if [[ "${1:-}" == "--sanitize" ]]; then
  OPTIX_SANITIZE=1
  shift
fi
if [[ "${OPTIX_SANITIZE:-0}" == 1 ]]; then
  root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
  OPTIX_BUILD_DIR="${OPTIX_BUILD_DIR:-$root/build-asan}"
  OPTIX_BUILD_TYPE="${OPTIX_BUILD_TYPE:-RelWithDebInfo}"
  san="-fsanitize=address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer"
  OPTIX_CMAKE_ARGS=(
    "-DCMAKE_C_FLAGS=$san" "-DCMAKE_CXX_FLAGS=$san"
    "-DCMAKE_C_FLAGS_RELWITHDEBINFO=-O2 -g1 -DNDEBUG" "-DCMAKE_CXX_FLAGS_RELWITHDEBINFO=-O2 -g1 -DNDEBUG"
    "-DCMAKE_EXE_LINKER_FLAGS=$san" "-DCMAKE_SHARED_LINKER_FLAGS=$san"
    -DOPTIX_BUILD_BENCH=OFF -DOPTIX_BUILD_FUZZERS=OFF
  )
  supp="$root/scripts/sanitizer/lsan.supp"
  export ASAN_OPTIONS="${ASAN_OPTIONS:-detect_leaks=1:halt_on_error=1:abort_on_error=1:strict_string_checks=1:check_initialization_order=1}"
  export LSAN_OPTIONS="${LSAN_OPTIONS:-suppressions=$supp:print_suppressions=0}"
  export UBSAN_OPTIONS="${UBSAN_OPTIONS:-print_stacktrace=1:halt_on_error=1}"
  ctest_extra=(-LE nosan)
fi
source "$(dirname "${BASH_SOURCE[0]}")/setup.sh"

optix_setup
cd "$OPTIX_BUILD_DIR"
optix_log "running the test suite"
ctest --output-on-failure -j2 "${ctest_extra[@]+"${ctest_extra[@]}"}" "$@"
optix_log "all tests passed"
