#!/usr/bin/env bash
# Where the time of an adaptive step goes, on the GPU machine:
#   source .device/prelude.sh && bash bench/gpu_profile.sh [BUILD_DIR]
# Per-phase times of scenes/paper/split_merge.toml after 600 steps (when high-resolution
# particles exist), variants that isolate sort size and decision cost, and Nsight Compute
# figures for the density and force kernels at that point.
set -uo pipefail
B=${1:-build-gpu}
S=scenes/paper/split_merge.toml
SB=$B/bench/scene_bench
run() { echo "-- $*"; $SB "$@" 2>&1 | grep -E "particles|levels|ms/step|phases"; }
run scenes/paper/high_res.toml --backend cuda --steps 200
run $S --backend cuda --warmup 30 --steps 200
run $S --backend cuda --warmup 600 --steps 200
run $S --backend cuda --warmup 600 --steps 200 --set adaptivity.capacity_factor=2.0
run $S --backend cuda --warmup 600 --steps 200 --set adaptivity.decide_interval=100000
if command -v ncu >/dev/null; then
  echo "-- ncu: density and forces at step ~600"
  ncu --clock-control none --kernel-name-base demangled -k "regex:DensityPass|ForcesPass" --launch-skip 1200 \
    --launch-count 2 --section SpeedOfLight --section Occupancy --section LaunchStats \
    --metrics smsp__thread_inst_executed_per_inst_executed.ratio,smsp__sass_average_branch_targets_threads_uniform.pct \
    $SB $S --backend cuda --warmup 600 --steps 4 2>&1 | grep -vE "^==PROF==|^ *-+ *$" | tail -80
fi
