#!/usr/bin/env bash
# One call on the GPU machine: build, GPU tests, scene benchmarks, paper scenarios.
#   source .device/prelude.sh && bash bench/gpu_run.sh
set -uo pipefail
OUTD=${OUT:-/tmp/out}
mkdir -p "$OUTD"
cmake -S . -B build-gpu $DEVICE_CMAKE_ARGS -DCMAKE_BUILD_TYPE=Release > "$OUTD/cmake.log" 2>&1 || { tail -30 "$OUTD/cmake.log"; exit 1; }
cmake --build build-gpu -j 16 > "$OUTD/build.log" 2>&1 || { grep -E "error" -A3 "$OUTD/build.log" | head -40; exit 1; }
echo "== ctest -L gpu"
ctest --test-dir build-gpu -L gpu -V 2>&1 | tee "$OUTD/ctest_gpu.log" | grep -E "parity|split_merge after|Passed|Failed|tests passed"
echo "== bench"
B=build-gpu/bench/scene_bench
{
  $B scenes/dam_break_pillar.toml --backend cuda --steps 500
  $B scenes/dam_break_pillar.toml --backend cuda --steps 2000 --set resolution.target_count=280000
} 2>&1 | tee "$OUTD/bench.log" | grep -E "RESULT|ms/step|phases"
echo "== paper scenarios (2 s simulated, H100)"
bash bench/paper_runs.sh build-gpu cuda 2>&1 | tee "$OUTD/paper.log"
