#!/usr/bin/env bash
# Installs an OPTIX build tree into a temporary prefix, then builds examples/ against the *installed* package twice:
# with CMake (find_package(optix)) and with pkg-config (optix.pc), and runs the result on the thesis calibration.
#
#   install_test.sh <build-dir> <source-dir> [cmake-executable]
#
# Exit code 0 when both builds work, non-zero otherwise (with the failing step's log on stderr).
set -euo pipefail

build_dir=$1
source_dir=$2
cmake_exe=${3:-cmake}
tmp=$(mktemp -d "${TMPDIR:-/tmp}/optix_install_test_XXXXXX")
trap 'rm -rf "$tmp"' EXIT

step() {  # step <name> <command...>: runs quietly, prints the log on failure
  local name=$1
  shift
  if ! "$@" >"$tmp/$name.log" 2>&1; then
    echo "install_test: step '$name' failed: $*" >&2
    cat "$tmp/$name.log" >&2
    exit 1
  fi
}

prefix="$tmp/prefix"
step install "$cmake_exe" --install "$build_dir" --prefix "$prefix"

config=$(find "$prefix" -name optixConfig.cmake -print -quit)
pc_file=$(find "$prefix" -name optix.pc -print -quit)
[[ -n "$config" ]] || { echo "install_test: optixConfig.cmake not installed" >&2; exit 1; }
[[ -n "$pc_file" ]] || { echo "install_test: optix.pc not installed" >&2; exit 1; }
[[ -f "$prefix/include/optix/types.hpp" ]] || { echo "install_test: headers not installed" >&2; exit 1; }

# 1. CMake package.
step configure "$cmake_exe" -S "$source_dir/examples" -B "$tmp/examples" -DCMAKE_BUILD_TYPE=Release \
  -DCMAKE_PREFIX_PATH="$prefix"
step build "$cmake_exe" --build "$tmp/examples" -j2
step run_cmake "$tmp/examples/calibration_info" "$source_dir/testdata/thesis_calib.yaml"
grep -q "floor mm/px at centre" "$tmp/run_cmake.log" || { cat "$tmp/run_cmake.log" >&2; exit 1; }

# 2. pkg-config.
export PKG_CONFIG_PATH="$(dirname "$pc_file")${PKG_CONFIG_PATH:+:$PKG_CONFIG_PATH}"
step pkgconfig pkg-config --cflags --libs optix
read -r -a flags <<<"$(pkg-config --cflags --libs optix)"
step build_pc "${CXX:-c++}" -std=c++17 -O1 "$source_dir/examples/calibration_info.cpp" -o "$tmp/calibration_info_pc" \
  "${flags[@]}"
step run_pc "$tmp/calibration_info_pc" "$source_dir/testdata/thesis_calib.yaml"
cmp -s "$tmp/run_cmake.log" "$tmp/run_pc.log" || { echo "install_test: the two builds disagree" >&2; exit 1; }

# 3. A bad calibration fails with exit code 2 and a message naming the file.
if "$tmp/examples/calibration_info" "$tmp/missing.yaml" 2>"$tmp/bad.log"; then
  echo "install_test: a missing calibration file was accepted" >&2
  exit 1
fi
grep -q "missing.yaml" "$tmp/bad.log" || { cat "$tmp/bad.log" >&2; exit 1; }

# 4. The integration examples on a tiny generated recording (41 frames, out 40 mm and back; needs optix_sim).
ex="$tmp/examples"
if [[ -x "$ex/make_demo_frames" ]]; then
  step demo_frames "$ex/make_demo_frames" "$tmp/demo"
  "$ex/track_file" "$tmp/demo/calib.yaml" "$tmp/demo/frames" >"$tmp/poses.csv" 2>"$tmp/track_file.log" ||
    { echo "install_test: track_file failed" >&2; cat "$tmp/track_file.log" >&2; exit 1; }
  # 41 frames plus the header; frame 20 is at (40, 10) mm and 5 degrees, within 1 mm and 0.2 degrees.
  [[ $(wc -l <"$tmp/poses.csv") -eq 42 ]] || { echo "install_test: track_file: not 41 poses" >&2; exit 1; }
  awk -F, '$1 == 20 { d = ($3 - 40) ^ 2 + ($4 - 10) ^ 2; if (d < 1 && ($5 - 5) ^ 2 < 0.04) ok = 1 } END { exit !ok }' \
    "$tmp/poses.csv" || { echo "install_test: track_file: frame 20 is off" >&2; cat "$tmp/poses.csv" >&2; exit 1; }
  step c_api_demo "$ex/c_api_demo" "$tmp/demo/calib.yaml" "$tmp"/demo/frames/*.pgm
  grep -q "last frame on target" "$tmp/c_api_demo.log" || { echo "install_test: c_api_demo did not end on target" >&2
    cat "$tmp/c_api_demo.log" >&2; exit 1; }
  step guidance_loop "$ex/guidance_loop" "$tmp/demo/calib.yaml" "$tmp/demo/frames" 21
  grep -q "ON TARGET" "$tmp/guidance_loop.log" || { cat "$tmp/guidance_loop.log" >&2; exit 1; }
  step custom_source "$ex/custom_source" "$tmp/demo/calib.yaml" "$tmp/demo/frames"
  if "$ex/c_api_demo" "$tmp/missing.yaml" "$tmp/demo/frames/frame_0000.pgm" 2>"$tmp/c_bad.log"; then
    echo "install_test: c_api_demo accepted a missing calibration" >&2
    exit 1
  fi
  grep -q "missing.yaml" "$tmp/c_bad.log" || { cat "$tmp/c_bad.log" >&2; exit 1; }
  echo "install_test: examples ran: track_file, c_api_demo, guidance_loop, custom_source"
fi

echo "install_test: installed package builds with CMake and pkg-config"
cat "$tmp/run_cmake.log"
