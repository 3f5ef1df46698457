#!/usr/bin/env bash
# The cubic spline + "gather" mixed-scale densities (docs/physics.md) on the GPU machine,
# in stages so that a short device window still brings something back:
#   source .device/prelude.sh && bash bench/gpu_gather.sh build   # build, ctest -L gpu, timings
#                                                                  # (graphs, row prefetch 1 and 2, gather)
#   source .device/prelude.sh && bash bench/gpu_gather.sh parity  # parity tests + high_res +-list (~5 min, estimated)
#   source .device/prelude.sh && bash bench/gpu_gather.sh quick   # parity tests + timings only
#   source .device/prelude.sh && bash bench/gpu_gather.sh minimal # parity tests + four timings (a low
#                                                                  # device budget; not yet timed itself)
#   source .device/prelude.sh && bash bench/gpu_gather.sh quality # quality sweep + paper ablation
#   source .device/prelude.sh && bash bench/gpu_gather.sh micro   # bench/micro_bench on the GPU (also after quick)
#   source .device/prelude.sh && bash bench/gpu_gather.sh scale   # the largest high_res that fits (issue 8), 3.9M to 150M
#   source .device/prelude.sh && bash bench/gpu_gather.sh ratio   # parity, whole 2 s runs with the defaults
#                                                                  # (issue 3's ratio), the copy ceiling, ncu per
#                                                                  # kernel, decide_interval
#   source .device/prelude.sh && bash bench/gpu_gather.sh pretest # the distance pretest (SPH_PRETEST=1) against
#                                                                  # the default build: whole runs, team-pass divergence
#   source .device/prelude.sh && bash bench/gpu_gather.sh queue   # the queued pretest (SPH_PRETEST=2) per queue
#                                                                  # size against the default build
#   source .device/prelude.sh && bash bench/gpu_gather.sh variants # the 25th session's H200 comparison in one
#                                                                  # short call (about 3 min): default, queued
#                                                                  # pretest (16) and SPH_TEAM_MIN_BLOCKS=10, whole runs
#   source .device/prelude.sh && bash bench/gpu_gather.sh all     # build, then bench/configs/gather_gpu.txt
#                                                                  # in what is left of ALL_S (default 560) s
# Outputs under $OUT (else /tmp/out).
set -uo pipefail
OUTD=${OUT:-/tmp/out}
# CMake and build logs stay on the machine (their errors are printed): the device tool
# brings back only a few files of $OUT, and the modes' own outputs should be among them.
LOGD=${LOGD:-/tmp/gather_logs}
mkdir -p "$OUTD" "$LOGD"
B=build-gpu
G='--set physics.density_kernel="cubic_spline" --set physics.mixed_kernel="gather"'
# The CUDA defaults before the 21st session (radix sort, no graphs): the baseline that the
# loops below compare the defaults with ("" is the current defaults, counting + graphs).
R0="--set performance.sort=radix --set performance.cuda_graphs=false"
RS="--set performance.sort=radix"             # graphs without the counting sort
NG="--set performance.cuda_graphs=false"      # the counting sort without graphs
SB=$B/bench/scene_bench  # the build mode points it at the row-prefetch builds in turn
# One scene_bench run and the lines of its report that the timings need.
run() { echo "-- $*"; $SB "$@" 2>&1 | grep -E "particles|levels|ms/step|phases|graphs|per particle"; }
t0=$(date +%s)
stamp() { echo "[+$(( $(date +%s) - t0 )) s] $*"; }
nvidia-smi --query-gpu=name,driver_version --format=csv,noheader | tee "$OUTD/card.txt"
git rev-parse --short HEAD 2> /dev/null | tee "$OUTD/commit.txt"
# The Release build tree of every mode (the script stops if CMake fails).
configure() {
  cmake -S . -B $B $DEVICE_CMAKE_ARGS -DCMAKE_BUILD_TYPE=Release > "$LOGD/cmake.log" 2>&1 || { tail -20 "$LOGD/cmake.log"; exit 1; }
}
# cmake --build of tree $1 into log $LOGD/$2 with $3 jobs, the targets (and any "-- -k 0")
# after; on failure the first errors are printed and it returns 1 (the modes go on with
# what did build).
build_in() {
  local dir=$1 log=$2 jobs=$3
  shift 3
  cmake --build "$dir" -j "$jobs" --target "$@" > "$LOGD/$log" 2>&1 ||
    { echo "build errors ($dir):"; grep -E "error" -A3 "$LOGD/$log" | head -20; return 1; }
}
# A build-time variant: tree $B-$1 configured with CMAKE_CUDA_FLAGS $2, then the targets
# after $3 (the jobs) built; says so when it fails (the logs stay in $LOGD).
build_variant() {
  local sfx=$1 flags=$2 jobs=$3
  shift 3
  cmake -S . -B $B-$sfx $DEVICE_CMAKE_ARGS -DCMAKE_BUILD_TYPE=Release -DCMAKE_CUDA_FLAGS="$flags" \
    > "$LOGD/cmake_$sfx.log" 2>&1 && build_in $B-$sfx build_$sfx.log "$jobs" "$@" ||
    { echo "variant $sfx ($flags): build failed (logs in $LOGD)"; return 1; }
}
# Whole 2000-step runs of high_res and split_merge with the scene_bench of each tree given,
# two rounds.
whole_runs() {
  local rep sb
  for rep in 1 2; do
    for sb in "$@"; do
      SB=$sb/bench/scene_bench
      echo "== $sb (round $rep)"
      run scenes/paper/high_res.toml --backend cuda --warmup 0 --steps 2000
      run scenes/paper/split_merge.toml --backend cuda --warmup 0 --steps 2000
    done
  done
}
# The parity tests and scene_bench only, built and the tests run (parity first: if the
# window closes during the timings, correctness is already known).
build_and_check_parity() {
  configure
  build_in $B build.log 16 test_gpu_parity scene_bench -- -k 0
  stamp "built"
  timeout 170 $B/tests/test_gpu_parity > "$OUTD/parity.log" 2>&1
}
# The micro-benchmarks on the GPU (sort, scan, kernel arithmetic; bench/micro), CSV in $OUT.
micro() {
  cmake --build $B -j 16 --target micro_bench > "$LOGD/build_micro.log" 2>&1 || { tail -20 "$LOGD/build_micro.log"; return; }
  $B/bench/micro_bench --backend cuda --sizes 32768,274625,4194304 --benchmark_format=csv \
    > "$OUTD/micro_cuda.csv" 2> "$OUTD/micro_cuda.err"
  echo "micro_bench exit $?"; cut -d, -f1,3,5,6,7,8 "$OUTD/micro_cuda.csv" | head -40
  stamp "micro done"
}
# Issue 8's scale figures: high_res single-scale from 3.9M particles up, a few steps each,
# ms/step and device bytes per particle, until a size does not fit (out of GPU memory
# is a clear error, DeviceError) or SCALE_S (default 480) seconds are spent; about 450
# million fit on an 80 GB H100 (24th session). time.dt = auto keeps the acoustic CFL bound
# at every spacing.
scale() {
  cmake --build $B -j 16 --target scene_bench > "$LOGD/build_scale.log" 2>&1 || { tail -20 "$LOGD/build_scale.log"; return; }
  nvidia-smi --query-gpu=memory.total,memory.used --format=csv,noheader
  local ts=$(date +%s)
  for n in 3944312 25000000 50000000 100000000 150000000 200000000 300000000 400000000 450000000 500000000; do
    [ $(( $(date +%s) - ts )) -lt ${SCALE_S:-480} ] || { echo "scale: time is up before $n"; break; }
    echo "-- high_res at target_count $n"
    local t1=$(date +%s)
    timeout 240 $B/bench/scene_bench scenes/paper/high_res.toml --backend cuda --steps 5 --warmup 2 \
      --set resolution.target_count=$n --set time.dt=auto > "$OUTD/scale_$n.log" 2>&1
    rc=$?
    echo "  $(( $(date +%s) - t1 )) s in all (building the scene included)"
    grep -E "particles|levels|ms/step|phases|per particle|error|memory" "$OUTD/scale_$n.log" | head -8
    [ $rc = 0 ] || { echo "scale: stopped at $n (exit $rc)"; break; }
  done
  stamp "scale done"
}
# The two whole 2 s runs through the CLI (statistics and probes every frame, no frames
# written) with the spindrift binary of build tree $1.
cli_runs() {
  for sc in high_res split_merge; do
    echo "== $sc through the CLI ($1), 2 s, frames off"
    $1/apps/spindrift run scenes/paper/$sc.toml --backend cuda --out /tmp/$sc --progress none \
      --set output.write_frames=false 2>&1 | grep -E "^wall"
  done
}
MODE=${1:-build}
[ "$MODE" = all ] && MODE=build && ALL=1
case "$MODE" in
parity)
  # The shortest window (about 5 minutes, estimated, not yet timed): the parity tests, then the two figures that
  # decide the GPU defaults first (high_res with and without the neighbour list).
  build_and_check_parity
  grep -E "FAILED|PASSED|SKIPPED" "$OUTD/parity.log" | head -20
  stamp "parity done"
  for nl in 0 64; do
    echo "-- high_res, neighbor_list=$nl"
    $B/bench/scene_bench scenes/paper/high_res.toml --backend cuda --steps 1000 --set performance.neighbor_list=$nl 2>&1 |
      grep -E "particles|ms/step|phases"
  done
  $B/bench/scene_bench scenes/paper/split_merge.toml --backend cuda --warmup 600 --steps 200 2>&1 | grep -E "particles|levels|ms/step|phases"
  stamp "done"
  ;;
quick)
  # A short device window: the parity tests and the scene timings only (graphs on and
  # off, the integration fused and not, device bytes at 3.9M), default build.
  build_and_check_parity
  grep -E "OK \]|max \|dx\||graphs:|fused|counting|heavy|neighbour list" "$OUTD/parity.log" | head -60
  grep -E "FAILED|PASSED|SKIPPED" "$OUTD/parity.log" | head -20  # never cut off by the lines above
  stamp "parity done"
  NF="--set performance.fuse_integrate=false"
  NL="--set performance.neighbor_list=64"
  echo "== neighbour list (performance.neighbor_list; lanes as given, else auto)"
  run scenes/paper/high_res.toml --backend cuda --steps 1000 $NL
  run scenes/paper/high_res.toml --backend cuda --steps 1000 $NL $R0
  run scenes/dam_break_pillar.toml --backend cuda --steps 500 --set performance.lanes_per_particle=1
  run scenes/dam_break_pillar.toml --backend cuda --steps 500 --set performance.lanes_per_particle=1 $NL
  run scenes/paper/split_merge.toml --backend cuda --warmup 600 --steps 200 $NL
  run scenes/paper/split_merge.toml --backend cuda --warmup 600 --steps 200 $NL --set performance.heavy_lanes=16
  for ng in "$R0" "$RS" "$NF" "$NG" ""; do
    run scenes/paper/high_res.toml --backend cuda --steps 1000 $ng
    run scenes/paper/split_merge.toml --backend cuda --warmup 600 --steps 200 $ng
    run scenes/dam_break_pillar.toml --backend cuda --steps 500 $ng
  done
  echo "== heavy lanes: the coarse particles next to fine ones in launches of their own (performance.heavy_lanes)"
  for hl in 8 16 32; do
    run scenes/paper/split_merge.toml --backend cuda --warmup 600 --steps 200 --set performance.heavy_lanes=$hl
    run scenes/paper/split_merge.toml --backend cuda --warmup 600 --steps 200 --set performance.heavy_lanes=$hl $R0
    eval run scenes/paper/split_merge.toml --backend cuda --warmup 600 --steps 200 --set performance.heavy_lanes=$hl $G
  done
  eval run scenes/paper/split_merge.toml --backend cuda --warmup 600 --steps 200 $G
  run scenes/paper/high_res.toml --backend cuda --steps 50 --set resolution.target_count=4000000 --set time.dt=0.0004 --memory
  run scenes/paper/high_res.toml --backend cuda --steps 50 --set resolution.target_count=4000000 --set time.dt=0.0004 $R0
  run scenes/paper/high_res.toml --backend cuda --steps 50 --set resolution.target_count=4000000 --set time.dt=0.0004 $NL
  stamp "timings done"
  micro
  ;;
minimal)
  # What is left when the session's device budget is low: correctness, then high_res with
  # the defaults (counting sort + graphs) and the old ones, split_merge, and device bytes at 3.9M.
  build_and_check_parity
  grep -E "FAILED|PASSED|SKIPPED" "$OUTD/parity.log" | head -20
  stamp "parity done"
  run scenes/paper/high_res.toml --backend cuda --steps 1000
  run scenes/paper/high_res.toml --backend cuda --steps 1000 $R0
  run scenes/paper/split_merge.toml --backend cuda --warmup 600 --steps 200
  run scenes/paper/high_res.toml --backend cuda --steps 50 --set resolution.target_count=4000000 --set time.dt=0.0004 --memory
  stamp "done"
  ;;
micro)
  configure
  micro
  ;;
scale)
  configure
  scale
  ;;
build)
  configure
  cmake --build $B -j 16 -- -k 0 > "$LOGD/build.log" 2>&1 || { echo "build errors:"; grep -E "error" -A3 "$LOGD/build.log" | head -20; }
  stamp "built"
  # The row-prefetch variants (core/base/macros.h, SPH_ROW_PREFETCH 1 and 2), scene_bench
  # only, built while the GPU tests run (the timings wait for them).
  for p in 1 2; do
    (cmake -S . -B $B-p$p $DEVICE_CMAKE_ARGS -DCMAKE_BUILD_TYPE=Release -DCMAKE_CUDA_FLAGS="-DSPH_ROW_PREFETCH=$p" \
       > "$LOGD/cmake_p$p.log" 2>&1 && cmake --build $B-p$p -j 6 --target scene_bench > "$LOGD/build_p$p.log" 2>&1 ||
       echo "row-prefetch $p build failed ($LOGD/build_p$p.log)") &
  done
  timeout 240 ctest --test-dir $B -L gpu -j 4 --timeout 200 > "$OUTD/ctest_gpu.log" 2>&1
  grep -E "tests passed|Failed|\*\*\*|Not Run" "$OUTD/ctest_gpu.log" | head -30
  stamp "ctest -L gpu done"
  wait  # the row-prefetch builds: every timing below runs on a quiet host
  stamp "variants built"
  for ng in "$R0" ""; do
    run scenes/paper/high_res.toml --backend cuda --steps 1000 $ng
    run scenes/paper/split_merge.toml --backend cuda --warmup 600 --steps 200 $ng
    run scenes/dam_break_pillar.toml --backend cuda --steps 500 $ng
  done
  echo "== the forces and the integration as two passes (performance.fuse_integrate=false)"
  NF="--set performance.fuse_integrate=false"
  run scenes/paper/high_res.toml --backend cuda --steps 1000 $NF
  run scenes/paper/split_merge.toml --backend cuda --warmup 600 --steps 200 $NF
  echo "== each of the two defaults alone: graphs with the radix sort, the counting sort without graphs"
  for ng in "$RS" "$NG"; do
    run scenes/paper/high_res.toml --backend cuda --steps 1000 $ng
    run scenes/paper/split_merge.toml --backend cuda --warmup 600 --steps 200 $ng
    run scenes/dam_break_pillar.toml --backend cuda --steps 500 $ng
  done
  for p in 1 2; do
    [ -x $B-p$p/bench/scene_bench ] || continue
    echo "== row prefetch $p (SPH_ROW_PREFETCH=$p), without and with graphs"
    SB=$B-p$p/bench/scene_bench
    for ng in "$R0" ""; do
      run scenes/paper/high_res.toml --backend cuda --steps 1000 $ng
      run scenes/paper/split_merge.toml --backend cuda --warmup 600 --steps 200 $ng
      run scenes/dam_break_pillar.toml --backend cuda --steps 500 $ng
    done
  done
  SB=$B/bench/scene_bench
  echo "== heavy lanes (performance.heavy_lanes), symmetric and gather densities"
  for hl in 8 16 32; do
    run scenes/paper/split_merge.toml --backend cuda --warmup 600 --steps 200 --set performance.heavy_lanes=$hl
    eval run scenes/paper/split_merge.toml --backend cuda --warmup 600 --steps 200 --set performance.heavy_lanes=$hl $G
  done
  eval run scenes/paper/split_merge.toml --backend cuda --warmup 600 --steps 200 $G
  run scenes/paper/high_res.toml --backend cuda --steps 1000 --set physics.density_kernel=\"cubic_spline\"
  echo "== per-step floor: the same scenes at 2,000 particles (launch and gap overhead)"
  for ng in "$R0" ""; do
    run scenes/paper/high_res.toml --backend cuda --steps 1000 --set resolution.target_count=2000 $ng
    run scenes/paper/split_merge.toml --backend cuda --warmup 600 --steps 200 --set resolution.target_count=2000 $ng
  done
  stamp "scene_bench done"
  for extra in "$R0" "" "$G"; do
    echo "== split_merge through the CLI, 2 s, frames off ${extra}"
    eval $B/apps/spindrift run scenes/paper/split_merge.toml --backend cuda --out /tmp/sm --progress none \
      --set output.write_frames=false $extra 2>&1 | grep -E "^wall"
    awk -F, 'END{print "final: level0 "$4", level1 "$5", splits "$8", merges "$9}' /tmp/sm/stats.csv
  done
  echo "== scale: high_res at 3.9M particles (device bytes per particle, counted)"
  run scenes/paper/high_res.toml --backend cuda --steps 50 --set resolution.target_count=4000000 --set time.dt=0.0004
  echo "== high_res through the CLI"
  $B/apps/spindrift run scenes/paper/high_res.toml --backend cuda --out /tmp/hr --progress none \
    --set output.write_frames=false 2>&1 | grep -E "^wall"
  stamp "done"
  if [ "${ALL:-0}" = 1 ]; then
    left=$(( ${ALL_S:-560} - ($(date +%s) - t0) ))
    echo "== gather_gpu.txt quality rows, at most $left s"
    timeout $left $B/bench/ablation --configs bench/configs/gather_gpu.txt --backend cuda --end 1.0 \
      --out "$OUTD/gather_gpu" > "$OUTD/gather_gpu.log" 2>&1
    echo "exit $?"; tail -15 "$OUTD/gather_gpu.log"
    d="$OUTD/gather_gpu"
    [ -d "$d/configs" ] && { find "$d/configs" -name '*.h5' -delete; tar czf "$d/configs.tgz" -C "$d" configs; rm -rf "$d/configs"; }
    stamp "all done"
  fi
  ;;
pretest)
  # The distance pretest of the neighbour search (build-time SPH_PRETEST=1, core/base/
  # macros.h; the same sums bit for bit) against the default build: whole 2 s runs of
  # both first, then the parity tests of the pretest build, more scenes, the CLI runs,
  # other lane counts, and the team passes' active threads per warp (ncu).
  configure
  build_variant pt "-DSPH_PRETEST=1" 8 scene_bench &
  build_in $B build.log 8 scene_bench
  wait
  stamp "built"
  # The timings first (the figure this mode is for), then the parity tests of the pretest build.
  for sb in $B-pt $B; do
    SB=$sb/bench/scene_bench
    echo "== $sb"
    run scenes/paper/split_merge.toml --backend cuda --warmup 0 --steps 2000
    run scenes/paper/high_res.toml --backend cuda --warmup 0 --steps 2000
  done
  stamp "whole runs done"
  build_in $B-pt build_pt2.log 16 test_gpu_parity spindrift
  stamp "built the parity tests"
  timeout 170 $B-pt/tests/test_gpu_parity > "$OUTD/parity_pt.log" 2>&1
  grep -E "FAILED|PASSED|SKIPPED" "$OUTD/parity_pt.log" | head -20
  stamp "parity done"
  for sb in $B-pt $B; do
    SB=$sb/bench/scene_bench
    echo "== $sb"
    run scenes/dam_break_pillar.toml --backend cuda --steps 500
    run scenes/paper/high_res.toml --backend cuda --warmup 0 --steps 2000 --set performance.neighbor_list=48
  done
  cli_runs $B-pt
  SB=$B-pt/bench/scene_bench
  # With the pretest a lane's share of pairs, not of candidates, sets its loop count,
  # so the best number of lanes may move away from "auto" (4 on split_merge, 1 on high_res).
  for l in 2 8 16; do
    run scenes/paper/split_merge.toml --backend cuda --warmup 0 --steps 2000 --set performance.lanes_per_particle=$l
  done
  for l in 2 4 8; do
    run scenes/paper/high_res.toml --backend cuda --warmup 0 --steps 2000 --set performance.lanes_per_particle=$l
  done
  stamp "lanes done"
  timeout 60 ncu --profile-from-start off --clock-control none --cache-control none --section WarpStateStats \
    --section SpeedOfLight --section LaunchStats --kernel-name regex:team_kernel --launch-count 2 $SB \
    scenes/paper/split_merge.toml --backend cuda --warmup 1000 --steps 1 --profile $NG 2>&1 |
    grep -E "team_kernel_dev|Duration  |Avg. Active Threads|Registers Per|Compute \(SM\)"
  stamp "done"
  ;;
queue)
  # The queued pretest (build-time SPH_PRETEST=2, SPH_QUEUE = QUEUES' sizes; core/base/
  # macros.h; the same sums in the same order) against the default build: whole 2 s runs
  # of high_res and split_merge for each queue size, then the parity tests of the first
  # queued build, other lane counts, and the team passes' active threads per warp (ncu).
  configure
  QUEUES=${QUEUES:-"16 8 32"}
  for qs in $QUEUES; do
    build_variant q$qs "-DSPH_PRETEST=2 -DSPH_QUEUE=$qs" 4 scene_bench &
  done
  build_in $B build.log 4 scene_bench
  wait
  stamp "built"
  whole_runs $B $(for qs in $QUEUES; do echo $B-q$qs; done)
  stamp "whole runs done"
  Q1=$B-q${QUEUES%% *}
  build_in $Q1 build_q2.log 16 test_gpu_parity
  timeout 170 $Q1/tests/test_gpu_parity > "$OUTD/parity_q.log" 2>&1
  grep -E "FAILED|PASSED|SKIPPED" "$OUTD/parity_q.log" | head -20
  stamp "parity done"
  SB=$Q1/bench/scene_bench
  for l in 2 8; do
    run scenes/paper/split_merge.toml --backend cuda --warmup 0 --steps 2000 --set performance.lanes_per_particle=$l
  done
  run scenes/paper/high_res.toml --backend cuda --warmup 0 --steps 2000 --set performance.lanes_per_particle=2
  run scenes/paper/high_res.toml --backend cuda --warmup 0 --steps 2000 --set performance.neighbor_list=48
  run scenes/paper/split_merge.toml --backend cuda --warmup 0 --steps 2000 --set performance.neighbor_list=48
  # With the body out of the candidate loop, cells of h (more candidates per neighbour,
  # less grid memory) may catch up with the scene's cells of h / 2.
  for sb in $Q1 $B; do
    SB=$sb/bench/scene_bench
    run scenes/paper/high_res.toml --backend cuda --warmup 0 --steps 2000 --set performance.cells_per_h=1
  done
  SB=$Q1/bench/scene_bench
  run scenes/dam_break_pillar.toml --backend cuda --steps 500
  stamp "lanes done"
  for sb in $Q1 $B; do
    timeout 60 ncu --profile-from-start off --clock-control none --cache-control none --section WarpStateStats \
      --section SpeedOfLight --section LaunchStats --kernel-name regex:team_kernel --launch-count 2 $sb/bench/scene_bench \
      scenes/paper/high_res.toml --backend cuda --warmup 1500 --steps 1 --profile $NG 2>&1 |
      grep -E "team_kernel_dev|Duration  |Avg. Active Threads|Registers Per|Compute \(SM\)"
  done
  stamp "done"
  ;;
variants)
  # The build-time variants that the 25th session timed on an H200 only (bench/results/
  # h200_20261223), for another card in one short call: the default build, the queued
  # pretest with 16 entries and 10 resident blocks per SM, built side by side, then whole
  # 2000-step runs of high_res and split_merge, two rounds, and the parity tests of the
  # queued build.
  configure
  build_variant q16 "-DSPH_PRETEST=2 -DSPH_QUEUE=16" 5 scene_bench test_gpu_parity &
  build_variant m10 "-DSPH_TEAM_MIN_BLOCKS=10" 5 scene_bench &
  build_in $B build.log 6 scene_bench
  wait
  stamp "built"
  whole_runs $B $B-q16 $B-m10
  stamp "whole runs done"
  timeout 120 $B-q16/tests/test_gpu_parity > "$OUTD/parity_q16.log" 2>&1
  grep -E "FAILED|PASSED|SKIPPED" "$OUTD/parity_q16.log" | head -20
  stamp "done"
  ;;
ratio)
  # Issue 3's ratio with the current defaults: the parity tests, whole 2000-step runs of
  # high_res and split_merge (twice each), the card's copy ceiling, where split_merge's
  # and high_res's steps go kernel by kernel (ncu: duration and DRAM bytes of every
  # kernel of the timed steps; graphs off so that each launch is seen), decide_interval.
  configure
  build_in $B build.log 16 test_gpu_parity scene_bench spindrift bandwidth -- -k 0
  stamp "built"
  timeout 170 $B/tests/test_gpu_parity > "$OUTD/parity.log" 2>&1
  grep -E "FAILED|PASSED|SKIPPED|graphs:" "$OUTD/parity.log" | head -30
  stamp "parity done"
  W="--warmup 0 --steps 2000"
  for rep in 1 2; do
    run scenes/paper/high_res.toml --backend cuda $W
    run scenes/paper/split_merge.toml --backend cuda $W
  done
  run scenes/paper/high_res.toml --backend cuda $W --set performance.neighbor_list=48
  run scenes/paper/high_res.toml --backend cuda $W $R0
  run scenes/paper/split_merge.toml --backend cuda $W $R0
  for di in 1 5 20 50; do
    run scenes/paper/split_merge.toml --backend cuda $W --set adaptivity.decide_interval=$di
  done
  stamp "whole runs done"
  $B/bench/bandwidth 2048 2>&1 | tee "$OUTD/bandwidth.txt"
  NCU="ncu --profile-from-start off --clock-control none --cache-control none --print-summary per-kernel"
  NCU="$NCU --metrics gpu__time_duration.sum,dram__bytes_read.sum,dram__bytes_write.sum"
  timeout 150 $NCU $SB scenes/paper/split_merge.toml --backend cuda --warmup 800 --steps 20 --profile $NG \
    > "$OUTD/ncu_split_merge.txt" 2>&1
  echo "ncu split_merge exit $?"
  timeout 120 $NCU $SB scenes/paper/high_res.toml --backend cuda --warmup 20 --steps 10 --profile $NG \
    > "$OUTD/ncu_high_res.txt" 2>&1
  echo "ncu high_res exit $?"
  stamp "ncu done"
  cli_runs $B
  stamp "done"
  ;;
quality)
  # Builds what it needs, so that it also runs first on a bare machine.
  configure
  build_in $B build_quality.log 16 ablation spindrift
  stamp "built"
  $B/bench/ablation --configs bench/configs/quality_sweep.txt --backend cuda --end 1.0 --out "$OUTD/quality_sweep" \
    > "$OUTD/quality_sweep.log" 2>&1
  tail -25 "$OUTD/quality_sweep.log"
  stamp "quality sweep done"
  timeout 400 bash bench/gpu_ablation.sh $B 2>&1 | tail -30
  stamp "paper ablation done"
  for d in "$OUTD/quality_sweep" "$OUTD/ablation"; do
    [ -d "$d/configs" ] && { find "$d/configs" -name '*.h5' -delete; tar czf "$d/configs.tgz" -C "$d" configs; rm -rf "$d/configs"; }
  done
  ;;
esac
