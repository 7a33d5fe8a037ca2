#!/usr/bin/env bash
# Fuzzes the file parsers with libFuzzer (+ ASan/UBSan) for a bounded time each. Not part of the default test
# run. Usage: scripts/fuzz.sh [SECONDS_PER_TARGET=60]
# Prints executions and findings per target; exits non-zero if any target found a crash.
set -euo pipefail
seconds=${1:-60}
root=$(cd "$(dirname "$0")/.." && pwd)
source "$root/scripts/setup.sh"
optix_install_packages
if ! command -v clang++ >/dev/null || ! ls /usr/lib/llvm-*/lib/clang/*/lib/linux/libclang_rt.fuzzer-x86_64.a >/dev/null 2>&1; then
  DEBIAN_FRONTEND=noninteractive apt-get install -y -q --no-install-recommends clang libclang-rt-14-dev >/dev/null
fi
build="$root/build-fuzz"
flags="-fsanitize=fuzzer-no-link,address,undefined -fno-omit-frame-pointer -g -O1"
cmake -S "$root" -B "$build" -DCMAKE_BUILD_TYPE=RelWithDebInfo -DCMAKE_C_COMPILER=clang -DCMAKE_CXX_COMPILER=clang++ \
  -DCMAKE_C_FLAGS="$flags" -DCMAKE_CXX_FLAGS="$flags" -DOPTIX_BUILD_FUZZERS=ON -DOPTIX_BUILD_TESTS=OFF \
  -DOPTIX_BUILD_TOOLS=OFF -DOPTIX_BUILD_BENCH=OFF >/dev/null
cmake --build "$build" -j"$(nproc)" --target fuzz_calibration fuzz_points_file fuzz_events fuzz_trajectory
status=0
for target in calibration points_file events trajectory; do
  work="$build/fuzz-work/$target"
  rm -rf "$work"; mkdir -p "$work/corpus" "$work/artifacts"
  cp "$root/tests/fuzz/corpus/$target/"* "$work/corpus/" 2>/dev/null || true
  log="$work/log.txt"
  if (cd "$work" && UBSAN_OPTIONS=halt_on_error=1 "$build/tests/fuzz/fuzz_$target" -max_total_time="$seconds" \
        -rss_limit_mb=2048 -artifact_prefix="$work/artifacts/" corpus >"$log" 2>&1); then
    result="no findings"
  else
    result="FINDING: see $work/artifacts and $log"; status=1
  fi
  runs=$(grep -Eo 'stat::number_of_executed_units: *[0-9]+|Done [0-9]+ runs' "$log" | grep -Eo '[0-9]+' | tail -1 || true)
  printf '%-12s %8s s  %10s executions  %s\n' "$target" "$seconds" "${runs:-?}" "$result"
done
exit $status
