#!/usr/bin/env bash
# Install missing build packages, configure and build everything (the CUDA targets too
# when nvcc is found), then run the CPU-labelled tests. Exits with ctest's status.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."

bash scripts/deps.sh
cmake -S . -B build -G Ninja -DCMAKE_BUILD_TYPE=Release
cmake --build build
# One test at a time: each test already uses every core through OpenMP, and two
# OpenMP programs sharing two cores slow each other down many times over.
exec ctest --test-dir build -L cpu --output-on-failure
