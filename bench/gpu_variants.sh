#!/usr/bin/env bash
# Build-time variants of the neighbour kernels on one card, then the paper's scenarios
# through the CLI with the default build. On the GPU machine, after carrying .device/:
#   source .device/prelude.sh && bash bench/gpu_variants.sh
# A variant uNbM builds with -DSPH_CANDIDATE_UNROLL=N (candidate loop unrolled N times,
# core/base/macros.h) and -DSPH_TEAM_MIN_BLOCKS=M (launch bounds of the team kernels,
# core/exec/cuda_exec.cuh; 0 = none); a suffix pK adds -DSPH_ROW_PREFETCH=K (the next
# row's cell offsets loaded before this row's candidates, core/neighbors/grid.h; 0 by
# default). u1b8 is the default build; the first variant is built in full and runs the
# CLI scenarios and ctest -L gpu.
set -uo pipefail
OUTD=${OUT:-/tmp/out}
mkdir -p "$OUTD"
nvidia-smi --query-gpu=name,driver_version --format=csv,noheader
VARIANTS=${VARIANTS:-"u1b8 u1b0 u4b8"}
FULL=${VARIANTS%% *}
for v in $VARIANTS; do
  u=${v#u}; u=${u%b*}; b=${v#*b}; b=${b%p*}; p=0
  case "$v" in *p*) p=${v##*p} ;; esac
  targets="--target scene_bench"
  jobs=${JOBS:-4}
  [ "$v" = "$FULL" ] && targets="" && jobs=${JOBS_FULL:-8}  # everything: ctest -L gpu at the end
  (cmake -S . -B "build-$v" $DEVICE_CMAKE_ARGS -DCMAKE_BUILD_TYPE=Release \
     -DCMAKE_CUDA_FLAGS="-DSPH_CANDIDATE_UNROLL=$u -DSPH_TEAM_MIN_BLOCKS=$b -DSPH_ROW_PREFETCH=$p" > "$OUTD/cmake_$v.log" 2>&1 &&
   cmake --build "build-$v" -j "$jobs" $targets -- -k 0 > "$OUTD/build_$v.log" 2>&1 ||
   echo "build $v failed (see build_$v.log)") &
done
wait
run() { local b=$1; shift; echo "-- $*"; "$b/bench/scene_bench" "$@" 2>&1 | grep -E "device bytes|levels|ms/step|phases"; }
for v in $VARIANTS; do
  [ -x "build-$v/bench/scene_bench" ] || continue
  echo "== variant $v"
  run "build-$v" scenes/paper/high_res.toml --steps 1000 --backend cuda
  run "build-$v" scenes/paper/split_merge.toml --warmup 600 --steps 200 --backend cuda
  run "build-$v" scenes/dam_break_pillar.toml --steps 500 --backend cuda
done
if [ -x build-$FULL/apps/spindrift ]; then
  echo "== the paper's scenarios through the CLI (default build, frames off)"
  bash bench/paper_runs.sh build-$FULL cuda
  echo "== the default scene through the CLI, frames on"
  build-$FULL/apps/spindrift run scenes/dam_break_pillar.toml --backend cuda --out /tmp/default --progress none 2>&1 | tail -4
  echo "== scale: high_res (cells_per_h 2) at 4 million particles"
  run build-$FULL scenes/paper/high_res.toml --backend cuda --steps 50 --set resolution.target_count=4000000 \
    --set time.dt=0.0004
  echo "== ctest -L gpu (default build, the 10 s GPU soak excluded)"
  ctest --test-dir build-$FULL -L gpu -E SoakGpu > "$OUTD/ctest_gpu.log" 2>&1
  grep -E "tests passed|Failed|\*\*\*|parity after" "$OUTD/ctest_gpu.log" | head -20
fi
