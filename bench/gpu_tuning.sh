#!/usr/bin/env bash
# Neighbour-search tuning on the GPU machine, against a baseline tree on the same card:
#   git archive OLD_COMMIT | tar -x -C base/    (here, before the call; base/ is untracked)
#   source .device/prelude.sh && BASE_DIR=base bash bench/gpu_tuning.sh
# Builds both trees in parallel; the card's memory ceilings; per-phase times of
# high_res, split_merge (step 600) and dam_break_pillar for the baseline and for
# performance.cells_per_h = 1, 2, 3 against lanes_per_particle 1, 2, 4, 8; ctest -L gpu; the CLI runs of high_res and
# split_merge; a 4M-particle scale run; an ncu pass over the density and force kernels.
# Ordered so that the most important figures come first when device time is short.
set -uo pipefail
OUTD=${OUT:-/tmp/out}
mkdir -p "$OUTD"
nvidia-smi --query-gpu=name,driver_version --format=csv,noheader
build() {  # SRC BUILD TAG JOBS TARGETS...
  local src=$1 dir=$2 tag=$3 jobs=$4
  shift 4
  cmake -S "$src" -B "$dir" $DEVICE_CMAKE_ARGS -DCMAKE_BUILD_TYPE=Release > "$OUTD/cmake_$tag.log" 2>&1 &&
    cmake --build "$dir" -j "$jobs" "$@" -- -k 0 > "$OUTD/build_$tag.log" 2>&1 || echo "build $tag failed (see build_$tag.log)"
}
[ -n "${BASE_DIR:-}" ] && build "$BASE_DIR" build-base base 4 --target scene_bench &
build . build-gpu cur "${JOBS:-12}" --target scene_bench spindrift bandwidth
wait
echo "== memory ceilings (bench/bandwidth)"
build-gpu/bench/bandwidth 2048
run() { local b=$1; shift; echo "-- $*"; "$b/bench/scene_bench" "$@" 2>&1 | grep -E "neighbours|device bytes|levels|ms/step|phases"; }
HR="scenes/paper/high_res.toml --steps 1000"
SM="scenes/paper/split_merge.toml --warmup 600 --steps 200"
DB="scenes/dam_break_pillar.toml --steps 500"
if [ -x build-base/bench/scene_bench ]; then
  echo "== baseline tree ($BASE_DIR)"
  for sc in "$HR" "$SM" "$DB"; do run build-base $sc --backend cuda; done
fi
# Search cells (cells_per_h) against lanes per particle (threads sharing a particle's
# candidates, strided within each row of cells).
for c in 1 2 3; do
  for L in 1 2 4 8; do
    [ $c = 3 ] && [ $L != 1 ] && continue
    echo "== current tree, cells_per_h $c, lanes $L"
    for sc in "$HR" "$SM" "$DB"; do
      run build-gpu $sc --backend cuda --set performance.cells_per_h=$c --set performance.lanes_per_particle=$L
    done
  done
done
for t in "${CLI_A:-1 1}" "${CLI_B:-2 4}"; do
  set -- $t
  for s in high_res split_merge; do
    echo "== CLI $s, cells_per_h $1, lanes $2"
    build-gpu/apps/spindrift run scenes/paper/$s.toml --backend cuda --out /tmp/cli_$s --progress none \
      --set output.write_frames=false --set performance.cells_per_h=$1 --set performance.lanes_per_particle=$2 2>&1 | tail -4
  done
done
echo "== scale: the high_res scene at 4 million particles"
run build-gpu scenes/paper/high_res.toml --backend cuda --steps 50 --set resolution.target_count=4000000 \
  --set time.dt=0.0004 --set performance.cells_per_h=${SCALE_C:-1}
echo "== ctest -L gpu (the 10 s GPU soak excluded)"
cmake --build build-gpu -j 16 -- -k 0 > "$OUTD/build_all.log" 2>&1 || echo "full build failed"
ctest --test-dir build-gpu -L gpu -E SoakGpu > "$OUTD/ctest_gpu.log" 2>&1
grep -E "tests passed|Failed|\*\*\*" "$OUTD/ctest_gpu.log" | head -20
echo "== ncu: density and forces of high_res (cells_per_h ${NCU_C:-1})"
if command -v ncu > /dev/null; then
  timeout 120 ncu --clock-control none --kernel-name regex:team_kernel_dev --launch-skip 40 --launch-count 2 \
    --metrics gpu__time_duration.sum,dram__bytes_read.sum,dram__bytes_write.sum,lts__t_bytes.sum,l1tex__t_bytes.sum,sm__warps_active.avg.pct_of_peak_sustained_active,launch__registers_per_thread,smsp__inst_executed.sum \
    build-gpu/bench/scene_bench scenes/paper/high_res.toml --backend cuda --steps 30 \
    --set performance.cells_per_h=${NCU_C:-1} > "$OUTD/ncu.log" 2>&1
  grep -E "team_kernel_dev|gpu__time|dram__|lts__|l1tex__|warps_active|registers|inst_executed" "$OUTD/ncu.log" | \
    sed -E 's/\(int, F\).*//' | cut -c1-160 | head -24
fi
