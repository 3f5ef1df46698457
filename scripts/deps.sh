#!/usr/bin/env bash
# Installs the Debian packages that building and testing Spindrift needs, if any are
# missing. Idempotent: does nothing (and touches no package list) when all are present.
# Needs root or sudo only when something has to be installed. The CUDA toolkit is not
# installed here: when /usr/local/cuda/bin/nvcc exists, CMake builds the CUDA backend.
set -euo pipefail

packages=(
  cmake ninja-build g++ pkg-config python3
  libtomlplusplus-dev libcli11-dev libhdf5-dev libfmt-dev libeigen3-dev
  libgtest-dev libstb-dev libpng-dev
  libbenchmark-dev  # bench/micro_bench (Google Benchmark)
  clang libclang-rt-14-dev  # scripts/fuzz.sh: libFuzzer (issue 9)
  libegl-dev libopengl-dev libgl-dev libglvnd-dev libegl-mesa0 libgl1-mesa-dri  # render/: EGL, GL 4.5, Mesa llvmpipe
)

missing=()
for p in "${packages[@]}"; do
  if ! dpkg -s "$p" >/dev/null 2>&1; then missing+=("$p"); fi
done

if [ "${#missing[@]}" -eq 0 ]; then
  echo "deps: all ${#packages[@]} build packages are installed"
  exit 0
fi

echo "deps: installing ${missing[*]}"
sudo=()
if [ "$(id -u)" -ne 0 ]; then
  if ! command -v sudo >/dev/null 2>&1; then
    echo "deps: missing packages (${missing[*]}) and not root, and sudo is not available;" >&2
    echo "deps: install them as root: apt-get install ${missing[*]}" >&2
    exit 1
  fi
  sudo=(sudo)
fi
"${sudo[@]}" apt-get update
"${sudo[@]}" env DEBIAN_FRONTEND=noninteractive apt-get install -y --no-install-recommends "${missing[@]}"
echo "deps: installed ${missing[*]}"
