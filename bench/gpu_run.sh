#!/usr/bin/env bash
# One call on the GPU machine: build, GPU tests, render tests on the NVIDIA EGL driver,
# per-phase profile, paper scenarios.
#   source .device/prelude.sh && bash bench/gpu_run.sh
set -uo pipefail
OUTD=${OUT:-/tmp/out}
mkdir -p "$OUTD"
nvidia-smi --query-gpu=name,driver_version --format=csv,noheader
cmake -S . -B build-gpu $DEVICE_CMAKE_ARGS -DCMAKE_BUILD_TYPE=Release > "$OUTD/cmake.log" 2>&1 || { tail -30 "$OUTD/cmake.log"; exit 1; }
cmake --build build-gpu -j 16 > "$OUTD/build.log" 2>&1 || { grep -E "error" -A3 "$OUTD/build.log" | head -40; exit 1; }
echo "== ctest -L gpu"
ctest --test-dir build-gpu -L gpu --output-on-failure > "$OUTD/ctest_gpu.log" 2>&1
grep -E "tests passed|Failed|\*\*\*|Not Run" "$OUTD/ctest_gpu.log" | head -30
echo "== render tests on the NVIDIA EGL driver"
ctest --test-dir build-gpu -R "EglContext|EglMissing|ScreenSpace|FluidRenderer" --output-on-failure > "$OUTD/ctest_render.log" 2>&1
grep -E "tests passed|Failed|\*\*\*" "$OUTD/ctest_render.log" | head -20
echo "== profile"
bash bench/gpu_profile.sh build-gpu 2>&1 | tee "$OUTD/profile.log"
echo "== paper scenarios (2 s simulated)"
bash bench/paper_runs.sh build-gpu cuda 2>&1 | tee "$OUTD/paper.log"
