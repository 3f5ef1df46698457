#!/usr/bin/env bash
# A short GPU call when device time is scarce: build, GPU tests, the detector's cost,
# compute-sanitizer memcheck on the split/merge test, two timings, the split_merge run.
#   source .device/prelude.sh && bash bench/gpu_quick.sh
set -uo pipefail
OUTD=${OUT:-/tmp/out}
mkdir -p "$OUTD"
nvidia-smi --query-gpu=name,driver_version --format=csv,noheader
cmake -S . -B build-gpu $DEVICE_CMAKE_ARGS -DCMAKE_BUILD_TYPE=Release > "$OUTD/cmake.log" 2>&1 || { tail -20 "$OUTD/cmake.log"; exit 1; }
cmake --build build-gpu -j 16 -- -k 0 > "$OUTD/build.log" 2>&1 || { echo "build errors:"; grep -E "error" -A3 "$OUTD/build.log" | head -20; }
echo "== ctest -L gpu"
ctest --test-dir build-gpu -L gpu -V > "$OUTD/ctest_gpu.log" 2>&1
grep -E "tests passed|Failed|\*\*\*|^soak|parity|ms per call|ms/step|share" "$OUTD/ctest_gpu.log" | head -40
echo "== compute-sanitizer memcheck, split/merge parity test"
timeout 70 compute-sanitizer --tool memcheck --error-exitcode 9 build-gpu/tests/test_gpu_parity \
  --gtest_filter=GpuParity.SplitMergeCountsPerLevelAgree > "$OUTD/memcheck.log" 2>&1
echo "memcheck exit $? : $(grep -E 'ERROR SUMMARY' "$OUTD/memcheck.log" | tail -1)"
SB=build-gpu/bench/scene_bench
$SB scenes/paper/high_res.toml --backend cuda --steps 500 2>&1 | grep -E "ms/step|phases"
$SB scenes/paper/split_merge.toml --backend cuda --warmup 600 --steps 200 2>&1 | grep -E "levels|ms/step|phases"
bash bench/paper_runs.sh build-gpu cuda 2>&1 | tail -8
