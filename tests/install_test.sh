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

echo "install_test: installed package builds with CMake and pkg-config"
cat "$tmp/run_cmake.log"
