#!/usr/bin/env bash
# The test command: installs missing Debian packages (as root), builds incrementally with warnings as errors,
# and runs the whole test suite with ctest. Exit code: 0 when everything passed, non-zero otherwise.
# Extra arguments go to ctest (e.g. scripts/test.sh -R calibration).
#
# scripts/test.sh --sanitize (or OPTIX_SANITIZE=1): the same suite built in build-asan (RelWithDebInfo)
# with AddressSanitizer + UndefinedBehaviorSanitizer; any finding aborts the test that hit it. Slow: not in CI.
set -euo pipefail
if [[ "${1:-}" == "--sanitize" ]]; then
  OPTIX_SANITIZE=1
  shift
fi
if [[ "${OPTIX_SANITIZE:-0}" == 1 ]]; then
  OPTIX_BUILD_DIR="${OPTIX_BUILD_DIR:-$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)/build-asan}"
  OPTIX_BUILD_TYPE="${OPTIX_BUILD_TYPE:-RelWithDebInfo}"
  # CMake takes these from the environment when it first configures build-asan.
  san="-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined"
  export CFLAGS="${CFLAGS:-} $san" CXXFLAGS="${CXXFLAGS:-} $san" LDFLAGS="${LDFLAGS:-} $san"
  export ASAN_OPTIONS="${ASAN_OPTIONS:-detect_leaks=1:abort_on_error=1:strict_string_checks=1}"
  export UBSAN_OPTIONS="${UBSAN_OPTIONS:-print_stacktrace=1:halt_on_error=1}"
fi
source "$(dirname "${BASH_SOURCE[0]}")/setup.sh"

optix_setup
cd "$OPTIX_BUILD_DIR"
optix_log "running the test suite"
ctest --output-on-failure -j2 "$@"
optix_log "all tests passed"
