#!/usr/bin/env bash
# The staged density pass (performance.staged_search, core/neighbors/staged.h) on the GPU
# machine, in one call (about 6-8 min):
#   source .device/prelude.sh && bash bench/gpu_staged.sh
# builds build-gpu (Release), runs the parity tests that cover the staged pass, then whole
# 2000-step runs of high_res with the staged pass off and on (with and without the
# 48-slot neighbour list, and at other staged capacities), the 4M-particle high_res, and
# ncu's launch and occupancy figures for the staged and the global density kernels.
# MODE=quick skips the capacities, the 4M runs and ncu. Output: $OUT/staged.log.
set -uo pipefail
OUTD=${OUT:-/tmp/out}
LOGD=${LOGD:-/tmp/staged_logs}
mkdir -p "$OUTD" "$LOGD"
LOG="$OUTD/staged.log"
B=build-gpu
MODE=${MODE:-full}
t0=$(date +%s)
stamp() { echo "[+$(( $(date +%s) - t0 )) s] $*"; }
{
  nvidia-smi --query-gpu=name,driver_version --format=csv,noheader
  git rev-parse --short HEAD 2> /dev/null
  stamp "configure and build"
  cmake -S . -B $B $DEVICE_CMAKE_ARGS -DCMAKE_BUILD_TYPE=Release > "$LOGD/cmake.log" 2>&1 || { tail -20 "$LOGD/cmake.log"; exit 1; }
  cmake --build $B -j 16 --target test_gpu_parity scene_bench > "$LOGD/build.log" 2>&1 ||
    { grep -E "error" -A3 "$LOGD/build.log" | head -30; exit 1; }
  grep -E "tile_kernel|spill|registers" "$LOGD/build.log" | head -5
  stamp "parity tests"
  $B/tests/test_gpu_parity --gtest_filter='*Staged*:*DamBreakSmall*:*NeighborList*' 2>&1 | grep -E "^\[ |parity after|Failure|Expected|Which|actual" | head -40
  SB=$B/bench/scene_bench
  run() {
    echo "-- $*"
    $SB "$@" 2>&1 | grep -E "particles|ms/step|phases|staged|per particle|rror|failure"
  }
  HR=scenes/paper/high_res.toml
  W="--backend cuda --warmup 0 --steps 2000"
  for rep in 1 2; do
    stamp "high_res whole runs, round $rep"
    run $HR $W --set performance.staged_search=false
    run $HR $W
    run $HR $W --set performance.neighbor_list=48
    run $HR $W --set performance.staged_search=false --set performance.neighbor_list=48
  done
  [ "$MODE" = quick ] && { stamp done; exit 0; }
  stamp "capacities"
  for cap in 2048 4096; do run $HR $W --set performance.staged_capacity=$cap; done
  stamp "4M particles"
  M="--backend cuda --warmup 20 --steps 200 --set resolution.target_count=4000000 --set time.dt=0.0004"
  run $HR $M --set performance.staged_search=false
  run $HR $M
  run $HR $M --set performance.staged_capacity=8192
  stamp "ncu"
  if command -v ncu > /dev/null; then
    for st in true false; do
      echo "-- ncu density, staged_search=$st"
      timeout 120 ncu --clock-control none -k regex:'tile_kernel|team_kernel' --launch-skip 200 --launch-count 2 \
        --section LaunchStats --section Occupancy --section SpeedOfLight \
        $SB $HR --backend cuda --warmup 0 --steps 150 --set performance.staged_search=$st \
        --set performance.cuda_graphs=false 2>&1 |
        grep -E "tile_kernel|team_kernel|Duration|Registers Per|Shared Memory Config|Dynamic Shared|Achieved Occupancy|Theoretical Occupancy|Block Limit|Memory Throughput|Compute \(SM\)" | head -40
    done
  fi
  stamp done
} 2>&1 | tee "$LOG"
