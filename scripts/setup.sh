# Shared set-up for scripts/test.sh and scripts/demo.sh (source it; do not run it).
#
#   optix_setup   installs the missing Debian 12 packages (apt-get, as root), configures the build directory
#                 and builds incrementally with all cores.
#
# Environment:
#   OPTIX_BUILD_DIR   build directory (default: <repo>/build)
#   OPTIX_BUILD_TYPE  CMake build type (default: Release)
#   OPTIX_NO_APT=1    never call apt-get; fail with the list of missing packages instead
#   OPTIX_JOBS        parallel build jobs (default: nproc)
#   OPTIX_CMAKE_ARGS  bash array of extra configure arguments (set by the sourcing script, e.g. test.sh --sanitize)

OPTIX_ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
OPTIX_BUILD_DIR="${OPTIX_BUILD_DIR:-$OPTIX_ROOT/build}"
OPTIX_BUILD_TYPE="${OPTIX_BUILD_TYPE:-Release}"
OPTIX_JOBS="${OPTIX_JOBS:-$(nproc)}"

# Everything the build, the tests and the demo need, all from Debian 12 (bookworm).
OPTIX_PACKAGES=(
  cmake g++ pkg-config
  libopencv-dev libeigen3-dev libceres-dev libcli11-dev catch2 nlohmann-json3-dev
  libaravis-dev libusb-1.0-0-dev aravis-tools ffmpeg
)

optix_log() { echo "[optix] $*" >&2; }

optix_missing_packages() {
  local pkg status
  for pkg in "${OPTIX_PACKAGES[@]}"; do
    status=$(dpkg-query -W -f='${Status}' "$pkg" 2>/dev/null || true)
    [[ "$status" == "install ok installed" ]] || echo "$pkg"
  done
}

optix_install_packages() {
  if ! command -v dpkg-query >/dev/null 2>&1; then
    optix_log "not a Debian system: install these yourself: ${OPTIX_PACKAGES[*]}"
    return 0
  fi
  local missing
  mapfile -t missing < <(optix_missing_packages)
  if [[ ${#missing[@]} -eq 0 ]]; then
    optix_log "all ${#OPTIX_PACKAGES[@]} required packages are installed"
    return 0
  fi
  if [[ "${OPTIX_NO_APT:-0}" == 1 ]]; then
    optix_log "missing packages (OPTIX_NO_APT=1): ${missing[*]}"
    return 1
  fi
  local sudo=()
  if [[ $(id -u) -ne 0 ]]; then
    if command -v sudo >/dev/null 2>&1; then
      sudo=(sudo)
    else
      optix_log "missing packages and not root: run as root or install: ${missing[*]}"
      return 1
    fi
  fi
  optix_log "installing: ${missing[*]}"
  "${sudo[@]}" env DEBIAN_FRONTEND=noninteractive apt-get update -q || return 1
  "${sudo[@]}" env DEBIAN_FRONTEND=noninteractive apt-get install -y -q --no-install-recommends "${missing[@]}" ||
    return 1
}

optix_build() {
  optix_log "configuring $OPTIX_BUILD_DIR ($OPTIX_BUILD_TYPE, warnings as errors)"
  mkdir -p "$OPTIX_BUILD_DIR"
  cmake -S "$OPTIX_ROOT" -B "$OPTIX_BUILD_DIR" -DCMAKE_BUILD_TYPE="$OPTIX_BUILD_TYPE" -DOPTIX_WERROR=ON \
    "${OPTIX_CMAKE_ARGS[@]+"${OPTIX_CMAKE_ARGS[@]}"}" >"$OPTIX_BUILD_DIR/configure.log" 2>&1 || {
    cat "$OPTIX_BUILD_DIR/configure.log" >&2
    optix_log "configure failed"
    return 1
  }
  optix_log "building with $OPTIX_JOBS jobs"
  cmake --build "$OPTIX_BUILD_DIR" -j"$OPTIX_JOBS" || {
    optix_log "build failed"
    return 1
  }
}

optix_setup() {
  optix_install_packages || return 1
  optix_build || return 1
}
