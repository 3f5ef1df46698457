#!/usr/bin/env bash
# Where the time of a step goes, on the GPU machine:
#   source .device/prelude.sh && bash bench/gpu_profile.sh [BUILD_DIR]
# Single-scale and adaptive (scenes/paper/split_merge.toml after 600 steps, when
# high-resolution particles exist) per-phase times; lanes per particle 1 and 4.
set -uo pipefail
B=${1:-build-gpu}
S=scenes/paper/split_merge.toml
SB=$B/bench/scene_bench
run() { echo "-- $*"; $SB "$@" 2>&1 | grep -E "particles|levels|ms/step|phases"; }
run scenes/dam_break_pillar.toml --backend cuda --steps 500
run scenes/paper/high_res.toml --backend cuda --steps 1000
for L in 1 4; do
  run $S --backend cuda --warmup 600 --steps 200 --set performance.lanes_per_particle=$L
done
run $S --backend cuda --warmup 30 --steps 200
