#!/usr/bin/env bash
# The neighbour walk's options and launch bounds on the GPU machine, one call per mode
# (26th session); every mode builds build-gpu (Release) first:
#   source .device/prelude.sh && MODE=skip bash bench/gpu_walk.sh    # (the default, about 3 min)
#     performance.boundary_skip off and on: the whole parity suite, whole 2000-step runs
#     of high_res, split_merge and dam_break_pillar, the 4M-particle high_res, ncu
#   source .device/prelude.sh && MODE=bounds bash bench/gpu_walk.sh  # (about 3 min)
#     SPH_DENSITY_MIN_BLOCKS: the default build (9) against the builds DB (default
#     "8 12"): whole high_res runs and 4M; with FB set also SPH_FORCES_MIN_BLOCKS FB
#   source .device/prelude.sh && MODE=fbounds bash bench/gpu_walk.sh # (about 3 min)
#     SPH_FORCES_MIN_BLOCKS: the default build (9) against FB (default "8 10")
#   source .device/prelude.sh && MODE=cells bash bench/gpu_walk.sh   # (about 2 min)
#     performance.boundary_cells_per_h 1 and 2: whole runs, early and late high_res steps,
#     4M particles, then the parity suite
#   source .device/prelude.sh && MODE=staged bash bench/gpu_walk.sh  # (about 3 min)
#     performance.staged_search (core/neighbors/staged.h): the parity tests that cover it,
#     whole high_res runs off and on (with and without the 48-slot neighbour list, at
#     other staged capacities), the 4M high_res, ncu of the staged and global kernels
#   source .device/prelude.sh && MODE=lanes bash bench/gpu_walk.sh   # (about 4 min)
#     SPH_DENSITY_LANES_MIN_BLOCKS / SPH_FORCES_LANES_MIN_BLOCKS (the two passes with
#     several lanes, split_merge's and low_res's teams of 4): the default build (8) against
#     DL (default "10 12") and FL (default "9 10"): whole split_merge, low_res and
#     high_res runs, then ncu of every kernel of a split_merge step in mid run
#   source .device/prelude.sh && MODE=order bash bench/gpu_walk.sh   # (about 3 min)
#     performance.team_order "forward" against "last_first" (the density and force
#     passes start from the last particle): its parity test, whole runs of the paper's
#     scenes and dam_break_pillar, the 4M scene, then ctest -L gpu (it builds every target)
#   source .device/prelude.sh && MODE=group bash bench/gpu_walk.sh   # (about 5 min)
#     performance.team_groups "none" against "walls" (the particles next to a wall first)
#     and "neighbors" (those with at least group_min_neighbors neighbours first): its
#     parity test, whole runs of the paper's scenes, low_res and dam_break_pillar, the 4M
#     scene, ncu of a late high_res step with and without, then ctest -L gpu (it builds
#     every target)
#   source .device/prelude.sh && MODE=adapt bash bench/gpu_walk.sh   # (about 10 min)
#     team_groups "none" against "walls": parity, whole runs of high_res and split_merge,
#     the 48-slot list, the 4M scene, ncu per-kernel times of 20 split_merge steps in mid
#     run for each, split_only and low_res, then every target and ctest -L gpu (QUICK=1:
#     up to the ncu of "none" and "walls", about 5 min; QUICK=2: parity, high_res,
#     split_merge and 4M only, about 3 min)
#   source .device/prelude.sh && MODE=rows bash bench/gpu_walk.sh    # (about 6 min)
#     performance.neighbor_list "row_bits" against the search: its parity tests, whole
#     high_res runs with team_groups none and walls (two rounds), the 4M scene, split_merge
#     none and walls, ncu per kernel of late high_res steps, then every target and
#     ctest -L gpu (QUICK=1: up to the ncu)
#   source .device/prelude.sh && MODE=dispatch bash bench/gpu_walk.sh # (QUICK=1: 226 s on an H200)
#     SPH_TEAM_DISPATCH=1 (warps draw their work from a ticket) against the default
#     launch: the parity suite on that build, whole runs of the paper's scenes, low_res,
#     dam_break_pillar and 4M, ncu of the team kernels, then ctest -L gpu (QUICK=1: no ctest)
#   source .device/prelude.sh && MODE=grid bash bench/gpu_walk.sh     # (QUICK=1: 254 s on an H200)
#     SPH_TEAM_GRID (the team launches' blocks per SM, "resident", "want"; GL, default
#     "16 resident want"): 4M and high_res (two rounds), split_merge and low_res, the
#     SPH_TEAM_DISPATCH=1 build (its parity tests, the four scenes twice), with NCU=1
#     ncu of 4M steps for 16 and want, then ctest -L gpu (QUICK=1: no ctest)
#   source .device/prelude.sh && MODE=split bash bench/gpu_walk.sh    # (33rd session, H100)
#     performance.lane_split "rows" and cells_per_h 2 on the adaptive scenes, low_res and
#     dam_break_pillar (two rounds), the parity test, the paper's list with both set, then
#     (QUICK=0) every target and ctest -L gpu
#   source .device/prelude.sh && MODE=auto bash bench/gpu_walk.sh    # (33rd session)
#     cells_per_h and lane_split "auto" (2 and "rows" on the CUDA backend): the parity
#     suite, high_res with lane_split candidates and rows, the adaptive scenes and low_res
#     with the new and the old defaults (two rounds), 4M, the paper's list, ctest -L gpu
#   source .device/prelude.sh && MODE=ab bash bench/gpu_walk.sh      # (34th session)
#     this tree against a copy of it with the patches of AB applied (AB=FILES, required;
#     the 35th session timed the rows path before the 34th session's row_chord this way
#     and dropped that patch, a tie): builds both side by side, the parity suite, high_res, split_merge,
#     split_only and low_res on both (two rounds), lanes per particle 2 and 8 on
#     split_merge and low_res, 4M, the paper's list, ctest -L gpu
#   source .device/prelude.sh && MODE=clear bash bench/gpu_walk.sh   # (35th session; 241 s on an H100, 36th)
#     adaptivity.split_clearance: the parity suite, whole split_merge runs at clearances 0,
#     0.3, 0.4, 0.5 and 0.6 (two rounds) against high_res, the paper's list, ctest -L gpu
#   source .device/prelude.sh && MODE=pdl bash bench/gpu_walk.sh   # (36th session)
#     the default build (SPH_PDL=1) against SPH_PDL=0: its parity suite, the paper's
#     scenes and the 4M column, two rounds
#   source .device/prelude.sh && MODE=fast bash bench/gpu_walk.sh   # (36th session)
#     the default build (fast CUDA math) against -DSPINDRIFT_CUDA_FAST_MATH=OFF (IEEE):
#     both parity suites, the paper's scenes and the 4M column, two rounds
#   source .device/prelude.sh && MODE=final bash bench/gpu_walk.sh   # (36th session, about 5 min)
#     the defaults once through: parity suite, the paper's scenes twice, 4M, the copy
#     ceiling and ncu's time, DRAM and L2 bytes per kernel of late steps of high_res,
#     split_merge and low_res (tables by bench/ncu_table.py, 39th session), the paper's
#     list, ctest -L gpu
#   source .device/prelude.sh && MODE=ceilings bash bench/gpu_walk.sh   # (39th session)
#     only the per-kernel table against the card's ceilings (as in MODE=final)
#   source .device/prelude.sh && MODE=defaults bash bench/gpu_walk.sh   # (39th session)
#     a change of defaults, short: ctest -L gpu, the paper's scenes and dam_break_pillar
#     (two rounds), 4M, the paper's list
#   source .device/prelude.sh && MODE=multirate bash bench/gpu_walk.sh  # (40th session)
#     adaptivity.multi_rate: ctest -L gpu, whole runs without and with it, the paper's list,
#     ncu's per-kernel table of split_merge with it
#   source .device/prelude.sh && MODE=skin bash bench/gpu_walk.sh  # (41st session)
#     the measured multi-rate skin (SkinPackPass) against the bound 2 alpha h_l it replaced
#     (a copy of this tree with bench/variants/s41_bound_skin.patch applied, built beside
#     it): the parity suite, whole runs of high_res, split_merge without and with
#     multi_rate, split_only with it and low_res on both builds (two rounds), the short
#     ablation list (bench/configs/multi_rate.txt) on this build, then every target and
#     ctest -L gpu (QUICK=1: not those, and the multi-rate parity tests only, PARITY=all:
#     every one); PREFETCH="1 2" builds SPH_ROW_PREFETCH 1 and 2 too and times high_res
#     with them; ABLATION=0 leaves the ablation list out
#   source .device/prelude.sh && MODE=lists bash bench/gpu_walk.sh   # (39th session)
#     settings only: neighbour lists with several lanes and the row bits at one lane on
#     low_res, lists on split_merge, high_res as the reference, two rounds
#   source .device/prelude.sh && MODE=retune bash bench/gpu_walk.sh   # (36th session)
#     settings only: lanes, cells_per_h, team groups and order, the row bits on high_res,
#     split_merge and low_res (two rounds), 4M with and without groups
#   source .device/prelude.sh && MODE=late bash bench/gpu_walk.sh    # (about 3 min)
#     a -lineinfo build; ncu (full set, source counters) of high_res's density and
#     force launches at step 1500 and at step 100; the source pages (SASS with stall
#     samples, CUDA lines) as gzipped CSV in $OUT
# Output: $OUT/walk_$MODE.log (CMake and build logs in $LOGD, default /tmp/walk_logs).
set -uo pipefail
OUTD=${OUT:-/tmp/out}
LOGD=${LOGD:-/tmp/walk_logs}
mkdir -p "$OUTD" "$LOGD"
MODE=${MODE:-skip}
case "$MODE" in skip | bounds | fbounds | cells | staged | lanes | late | order | group | adapt | rows | dispatch | grid | split | auto | ab | clear | pdl | fast | final | retune | lists | defaults | ceilings | multirate | skin) ;; *) echo "MODE must be skip, bounds, fbounds, cells, staged, lanes, late, order, group, adapt, rows, dispatch, grid, split, auto, ab, clear, pdl, fast, final, retune, lists, defaults, ceilings, multirate or skin, not '$MODE'" >&2; exit 2 ;; esac
[ "$MODE" != ab ] || [ -n "${AB:-}" ] || { echo "MODE=ab needs AB='PATCH...' (patch files against this tree, e.g. in bench/variants/)" >&2; exit 2; }
LOG="$OUTD/walk_$MODE.log"
B=build-gpu
t0=$(date +%s)
stamp() { echo "[+$(( $(date +%s) - t0 )) s] $*"; }
{
  nvidia-smi --query-gpu=name,driver_version --format=csv,noheader
  git rev-parse --short HEAD 2> /dev/null
  stamp "configure and build"
  if [ "$MODE" = fast ]; then  # the IEEE variant builds beside the default build
    trap 'kill $(jobs -p) 2> /dev/null' EXIT
    (cmake -S . -B $B-ieee $DEVICE_CMAKE_ARGS -DCMAKE_BUILD_TYPE=Release -DSPINDRIFT_CUDA_FAST_MATH=OFF > "$LOGD/cmake_ieee.log" 2>&1 &&
       cmake --build $B-ieee -j 8 --target scene_bench test_gpu_parity > "$LOGD/build_ieee.log" 2>&1 || echo "build ieee failed") &
  fi
  if [ "$MODE" = skin ]; then  # the variant (the bound as the skin) builds beside the default build
    rm -rf "$LOGD/ab_tree" && mkdir -p "$LOGD/ab_tree" &&
      tar -c --exclude='./build*' --exclude='./.git' . | tar -x -C "$LOGD/ab_tree" || exit 1
    (cd "$LOGD/ab_tree" && patch -p1 -s < bench/variants/s41_bound_skin.patch) || { echo "the patch does not apply"; exit 1; }
    (cmake -S "$LOGD/ab_tree" -B $B-ab $DEVICE_CMAKE_ARGS -DCMAKE_BUILD_TYPE=Release > "$LOGD/cmake_ab.log" 2>&1 &&
       cmake --build $B-ab -j ${VJ:-8} --target scene_bench > "$LOGD/build_ab.log" 2>&1 || echo "build ab failed") &
    for p in ${PREFETCH:-}; do  # PREFETCH="1 2": the row prefetch builds (SPH_ROW_PREFETCH), high_res only
      (cmake -S . -B $B-p$p $DEVICE_CMAKE_ARGS -DCMAKE_BUILD_TYPE=Release -DCMAKE_CUDA_FLAGS="-DSPH_ROW_PREFETCH=$p" \
         > "$LOGD/cmake_p$p.log" 2>&1 && cmake --build $B-p$p -j ${VJ:-8} --target scene_bench > "$LOGD/build_p$p.log" 2>&1 ||
         echo "build p$p failed") &
    done
  fi
  cmake -S . -B $B $DEVICE_CMAKE_ARGS -DCMAKE_BUILD_TYPE=Release > "$LOGD/cmake.log" 2>&1 || { tail -20 "$LOGD/cmake.log"; exit 1; }
  TARGETS="test_gpu_parity scene_bench"
  QUICK=${QUICK:-0}  # MODE=group with QUICK=1: parity test, high_res, split_merge and 4M only; MODE=adapt: up to its ncu
  [ "$MODE" = order ] || [ "$MODE" = auto ] || [ "$MODE" = ab ] || [ "$MODE" = clear ] || [ "$MODE" = final ] || [ "$MODE" = defaults ] || [ "$MODE" = multirate ] || { [ "$MODE" = group ] && [ "$QUICK" = 0 ]; } && TARGETS=all  # their ctest -L gpu needs every test
  [ "$MODE" = ceilings ] && TARGETS="scene_bench bandwidth"
  [ "$MODE" = multirate ] && [ "$QUICK" = 1 ] && TARGETS="scene_bench ablation"
  [ "$MODE" = skin ] && TARGETS="scene_bench ablation test_gpu_parity"  # every target after the timings
  cmake --build $B -j 16 --target $TARGETS > "$LOGD/build.log" 2>&1 ||
    { grep -E "error" -A3 "$LOGD/build.log" | head -30; exit 1; }
  grep -E "tile_kernel|spill|registers" "$LOGD/build.log" | head -5
  SB=$B/bench/scene_bench
  run() {
    echo "-- $*"
    $SB "$@" 2>&1 | grep -E "particles|ms/step|phases|staged|skin|per particle|rror|failure"
  }
  # Whole runs of each scene given, team_groups "none" then "walls" (modes group, adapt).
  none_walls() {
    local sc
    for sc in "$@"; do
      run $sc $W --set performance.team_groups='"none"'
      run $sc $W --set performance.team_groups='"walls"'
    done
  }
  # ncu's per-kernel times of $4 steps of scene $2 after $3 warm-up steps (graphs off), the
  # options after them added, into $OUTD/$1; prints the kernels and their times.
  ncu_times() {
    local file=$1 scene=$2 warmup=$3 steps=$4
    shift 4
    timeout 100 ncu --clock-control none --profile-from-start off --print-summary per-kernel \
      --metrics gpu__time_duration.sum $SB $scene --backend cuda --warmup $warmup --steps $steps --profile \
      --set performance.cuda_graphs=false "$@" > "$OUTD/$file" 2>&1
    grep -E "^  [a-zA-Z_].*\(|gpu__time_duration" "$OUTD/$file" | sed -E 's/^(.{150}).*/\1/' | head -80
  }
  # Issue 8's per-kernel table against the card's ceilings (39th session): the copy
  # ceiling (bench/bandwidth), then ncu with DRAM and L2 bytes per kernel (caches kept
  # between kernels, as in a real step) of high_res's steps 1500-1509 and of
  # split_merge's and low_res's late steps, each turned into a table by bench/ncu_table.py
  # (also runnable on the fetched files).
  ceilings() {
    local sc tag warm
    $B/bench/bandwidth 2048 > "$OUTD/bandwidth.txt" 2>&1 && cat "$OUTD/bandwidth.txt"
    for tag in high_res split_merge low_res; do
      sc=scenes/paper/$tag.toml; warm=1500
      [ $tag = low_res ] && warm=750  # its 2 ms steps: the same simulated time
      timeout 150 ncu --clock-control none --cache-control none --profile-from-start off \
        --print-summary per-kernel --metrics gpu__time_duration.sum,dram__bytes_read.sum,dram__bytes_write.sum,lts__t_bytes.sum \
        $SB $sc --backend cuda --warmup $warm --steps 10 --profile --set performance.cuda_graphs=false \
        > "$OUTD/ncu_ceil_$tag.txt" 2>&1 || echo "ncu $tag: exit $?"
      if command -v python3 > /dev/null; then
        python3 bench/ncu_table.py "$OUTD/ncu_ceil_$tag.txt" --bandwidth "$OUTD/bandwidth.txt" 2>&1 | head -12
      fi
    done
  }
  # QUICK=1 stops here; otherwise every target, then ctest -L gpu.
  quick_or_ctest() {
    [ "$QUICK" = 1 ] && { stamp "done (QUICK=1)"; exit 0; }
    stamp "every target, ctest -L gpu"
    cmake --build $B -j 16 > "$LOGD/build_all.log" 2>&1 || grep -E "error" -A3 "$LOGD/build_all.log" | head -20
    timeout 200 ctest --test-dir $B -L gpu 2>&1 | tail -8
    stamp "done"
  }
  HR=scenes/paper/high_res.toml
  W="--backend cuda --warmup 0 --steps 2000"
  M="--backend cuda --warmup 20 --steps 200 --set resolution.target_count=4000000 --set time.dt=0.0004"
  # Builds $B-<sfx><n> with -D<macro>=<n> for each n of the list, side by side (the
  # targets $4, default scene_bench).
  build_variants() {
    local sfx=$1 macro=$2 list=$3 targets=${4:-scene_bench} n
    for n in $list; do
      (cmake -S . -B $B-$sfx$n $DEVICE_CMAKE_ARGS -DCMAKE_BUILD_TYPE=Release -DCMAKE_CUDA_FLAGS="-D$macro=$n" \
         > "$LOGD/cmake_$sfx$n.log" 2>&1 && cmake --build $B-$sfx$n -j ${VJ:-4} --target $targets > "$LOGD/build_$sfx$n.log" 2>&1 ||
         echo "build $sfx$n failed") &
    done
  }
  # Two rounds over the builds $1 (a build whose scene_bench is missing is named and
  # skipped): SB set to each build's scene_bench, then the function $2 with the round.
  time_builds() {
    local builds=$1 body=$2 rep t
    for rep in $(seq 1 ${ROUNDS:-2}); do
      for t in $builds; do
        [ -x "$t/bench/scene_bench" ] || { echo "== $t: no scene_bench (its build failed)"; continue; }
        SB=$t/bench/scene_bench
        echo "== $t (round $rep)"
        $body $rep
      done
    done
    SB=$B/bench/scene_bench
  }
  # A launch-bound sweep: the default build against the builds of build_variants, then
  # whole high_res runs (two rounds) and the 4M scene (first round).
  hr_runs() {
    run $HR $W
    [ $1 = 1 ] && run $HR $M
  }
  # Any further "sfx macro list" triples are built alongside and timed in the same rounds.
  bounds_sweep() {
    local builds="$B" n
    while [ $# -ge 3 ]; do
      build_variants "$1" "$2" "$3"
      for n in $3; do builds="$builds $B-$1$n"; done
      shift 3
    done
    wait
    stamp "variants built"
    time_builds "$builds" hr_runs
  }
  SM=scenes/paper/split_merge.toml
  LR=scenes/paper/low_res.toml
  if [ "$MODE" = lanes ]; then
    # The bounds of the passes with several lanes: split_merge and low_res run teams of 4.
    DL=${DL:-10 12}
    FL=${FL:-9 10}
    build_variants dl SPH_DENSITY_LANES_MIN_BLOCKS "$DL"
    build_variants fl SPH_FORCES_LANES_MIN_BLOCKS "$FL"
    wait
    stamp "variants built"
    grep -hE "ptxas info.*team_kernel|spill" "$LOGD"/build_dl*.log "$LOGD"/build_fl*.log 2> /dev/null | head -5
    lanes_runs() {
      run $SM $W
      run $LR $W
      [ $1 = 1 ] && run $HR $W
    }
    time_builds "$B $(for n in $DL; do echo $B-dl$n; done) $(for n in $FL; do echo $B-fl$n; done)" lanes_runs
    stamp "ncu: every kernel of a split_merge step in mid run"
    if command -v ncu > /dev/null; then
      timeout 240 ncu --clock-control none --launch-skip 12000 --launch-count 60 \
        --section LaunchStats --section Occupancy --section SpeedOfLight \
        $SB $SM --backend cuda --warmup 0 --steps 2000 --set performance.cuda_graphs=false > "$OUTD/ncu_split_merge.txt" 2>&1
      grep -E "^  [a-zA-Z_].*\(|Duration|Waves Per SM|Registers Per|Achieved Occupancy|Grid Size|Block Size" \
        "$OUTD/ncu_split_merge.txt" | sed -E 's/^(.{160}).*/\1/' | head -400
    fi
  elif [ "$MODE" = order ]; then
    # performance.team_order "forward" against "last_first" ("auto" is last_first in the
    # adaptive scenes): the parity test, whole runs of the paper's scenes and of
    # dam_break_pillar, the 4M scene. (The 27th session's first run of this mode, at
    # e532a7d + 46d8bd2, compared builds with the order fixed at build time and also timed
    # a flattened candidate loop, SPH_FLAT_WALK, since removed: walk_order.log.)
    stamp "parity test"
    $B/tests/test_gpu_parity --gtest_filter='*TeamOrder*' 2>&1 | grep -E "^\[  |Failure|max" | head -20
    SO=scenes/paper/split_only.toml
    TO="--set performance.team_order"
    for rep in 1 2; do
      stamp "whole runs, round $rep"
      scenes="$SM $HR"
      [ $rep = 1 ] && scenes="$SM $SO $HR $LR scenes/dam_break_pillar.toml"
      for sc in $scenes; do
        run $sc $W $TO='"forward"'
        run $sc $W $TO='"last_first"'
      done
    done
    stamp "4M particles"
    run $HR $M $TO='"forward"'
    run $HR $M $TO='"last_first"'
    stamp "ctest -L gpu"
    timeout 120 ctest --test-dir $B -L gpu 2>&1 | tail -4
  elif [ "$MODE" = group ]; then
    # performance.team_groups (the 28th session's first run of this mode).
    stamp "parity tests"
    $B/tests/test_gpu_parity --gtest_filter='*TeamGroups*:*TeamOrder*' 2>&1 | grep -E "^\[  |Failure|max" | head -20
    G="--set performance.team_groups"
    GN="--set performance.group_min_neighbors"
    for rep in 1 2; do
      stamp "whole runs, round $rep"
      for sc in $HR $SM; do
        run $sc $W $G='"none"'
        run $sc $W $G='"walls"'
        [ $rep = 1 ] && [ "$QUICK" = 0 ] && { run $sc $W $G='"neighbors"'; run $sc $W $G='"neighbors"' $GN=16; }
      done
    done
    if [ "$QUICK" = 1 ]; then
      stamp "4M particles"
      run $HR $M $G='"none"'
      run $HR $M $G='"walls"'
      stamp "done (QUICK=1)"
      exit 0
    fi
    stamp "split_only, low_res, dam_break_pillar"
    none_walls scenes/paper/split_only.toml $LR scenes/dam_break_pillar.toml
    stamp "4M particles"
    run $HR $M $G='"none"'
    run $HR $M $G='"walls"'
    if command -v ncu > /dev/null; then
      for g in none walls; do
        stamp "ncu, density and forces of high_res step 1500, team_groups $g"
        timeout 200 ncu --clock-control none -k regex:team_kernel --launch-skip 3000 --launch-count 2 --set full \
          $SB $HR --backend cuda --warmup 0 --steps 1505 --set performance.cuda_graphs=false $G=\"$g\" > "$LOGD/ncu_group_$g.txt" 2>&1
        grep -E "team_kernel|Duration|Achieved Occupancy|Memory Throughput|Executed Ipc|Avg. Active Threads|Avg. Not Predicated|L1/TEX Hit|L2 Hit|Executed Instructions  " \
          "$LOGD/ncu_group_$g.txt" | sed -E 's/^(.{160}).*/\1/' | head -40
      done
    fi
    stamp "ctest -L gpu"
    timeout 150 ctest --test-dir $B -L gpu 2>&1 | tail -6
  elif [ "$MODE" = adapt ]; then
    # 29th session: team_groups "none" against "walls" (flags computed where read, 20cc984),
    # whether the walls-first order shortens the adaptive scenes' team passes at all (ncu
    # per-kernel summary of 20 steps in mid run, graphs off), the 48-slot list, then every
    # other target and ctest -L gpu with what is left of the call. The most wanted first.
    stamp "parity tests"
    $B/tests/test_gpu_parity --gtest_filter='*TeamGroups*:*TeamOrder*' 2>&1 | grep -E "^\[  |Failure|max" | head -20
    G="--set performance.team_groups"
    stamp "whole runs, round 1"
    none_walls $HR $SM
    stamp "4M particles"
    run $HR $M $G='"none"'
    run $HR $M $G='"walls"'
    [ "$QUICK" = 2 ] && { stamp "done (QUICK=2)"; exit 0; }
    stamp "the 48-slot neighbour list"
    run $HR $W --set performance.neighbor_list=48
    run $SM $W --set performance.neighbor_list=48
    if command -v ncu > /dev/null; then
      NCUS="none walls list"
      [ "$QUICK" = 1 ] && NCUS="none walls"
      for g in $NCUS; do
        stamp "ncu per kernel, split_merge steps 1000-1020, $g"
        o="$G=\"$g\""
        [ $g = list ] && o="--set performance.neighbor_list=48"
        ncu_times ncu_sm_$g.txt $SM 1000 20 $o
      done
    fi
    [ "$QUICK" = 1 ] && { stamp "done (QUICK=1)"; exit 0; }
    stamp "whole runs, round 2"
    none_walls $HR $SM
    stamp "split_only, low_res"
    none_walls scenes/paper/split_only.toml $LR
    stamp "every target, ctest -L gpu"
    cmake --build $B -j 16 > "$LOGD/build_all.log" 2>&1 || grep -E "error" -A3 "$LOGD/build_all.log" | head -20
    timeout 150 ctest --test-dir $B -L gpu 2>&1 | tail -8
    stamp "done"
  elif [ "$MODE" = rows ]; then
    # 30th session: performance.neighbor_list = "row_bits" (a bit per candidate of the
    # search's rows, in the reorder's free scratch; "auto" on CUDA for single-scale scenes
    # of one lane) against the search (neighbor_list = 0), with team_groups none and walls
    # (the walls' flags stored again); parity first, then whole runs, 4M, the adaptive
    # scenes, ncu per kernel of late high_res steps, then ctest -L gpu.
    stamp "parity tests"
    $B/tests/test_gpu_parity --gtest_filter='*RowBits*:*TeamGroups*' 2>&1 | grep -E "^\[  |Failure|max" | head -24
    G="--set performance.team_groups"
    RB="--set performance.neighbor_list=\"row_bits\""
    NL="--set performance.neighbor_list=0"
    for rep in 1 2; do
      stamp "high_res, round $rep"
      run $HR $W $G='"walls"' $NL
      run $HR $W
      run $HR $W $G='"none"' $RB
    done
    stamp "4M particles"
    run $HR $M $NL
    run $HR $M
    stamp "the adaptive scenes, none and walls; low_res and dam_break_pillar (defaults)"
    none_walls $SM
    run $LR $W
    run scenes/dam_break_pillar.toml $W
    # Per kernel: time, registers, active warps, warp instructions, threads per
    # instruction, local-memory (spill) loads: what the density pass's extra 28 us are.
    RM=gpu__time_duration.sum,launch__registers_per_thread,sm__warps_active.avg.pct_of_peak_sustained_active
    RM=$RM,smsp__inst_executed.sum,smsp__thread_inst_executed_per_inst_executed.ratio
    RM=$RM,l1tex__t_bytes_pipe_lsu_mem_local_op_ld.sum
    if command -v ncu > /dev/null; then
      for v in search row_bits; do
        stamp "ncu per kernel, high_res steps 1500-1510, $v"
        o="$NL"
        [ $v = row_bits ] && o="$RB"
        ncu_times ncu_hr_$v.txt $HR 1500 10 $o
        # The team kernels again with the counters (a separate call: a metric this ncu
        # lacks then costs these lines only).
        timeout 100 ncu --clock-control none --profile-from-start off --print-summary per-kernel -k regex:team_kernel \
          --metrics "$RM" $SB $HR --backend cuda --warmup 1500 --steps 4 --profile \
          --set performance.cuda_graphs=false $o > "$OUTD/ncu_hr_counters_$v.txt" 2>&1
        grep -E "^  [a-zA-Z_].*\(|gpu__time|launch__reg|sm__warps|smsp__inst|smsp__thread|l1tex__t|ERR" \
          "$OUTD/ncu_hr_counters_$v.txt" | sed -E 's/^(.{150}).*/\1/' | head -30
      done
    fi
    quick_or_ctest
  elif [ "$MODE" = dispatch ]; then
    # 31st session: SPH_TEAM_DISPATCH=1 (the team kernels' warps draw their work from a
    # ticket, in launches of the blocks the SMs hold) against the default grid-stride
    # launch; the parity suite on that build, then whole runs of the paper's scenes,
    # low_res, dam_break_pillar and 4M (two rounds), ncu per kernel of split_merge and
    # high_res steps for both, then (QUICK=0) every target and ctest -L gpu.
    build_variants dt SPH_TEAM_DISPATCH 1 "scene_bench test_gpu_parity"
    stamp "parity tests, the default build (row bits and groups)"
    $B/tests/test_gpu_parity --gtest_filter='*RowBits*:*TeamGroups*' 2>&1 | grep -E "^\[  |Failure|max" | head -24
    wait
    stamp "variant built; its parity suite"
    grep -hE "spill|error" "$LOGD"/build_dt1.log 2> /dev/null | head -5
    timeout 200 $B-dt1/tests/test_gpu_parity 2>&1 | grep -E "^\[  (PASSED|FAILED)|Failure|tests ran" | head -24
    dispatch_runs() {
      run $HR $W
      run $SM $W
      run $LR $W
      [ $1 = 1 ] && { run scenes/paper/split_only.toml $W; run scenes/dam_break_pillar.toml $W; run $HR $M; }
    }
    time_builds "$B $B-dt1" dispatch_runs
    if command -v ncu > /dev/null; then
      for t in $B $B-dt1; do
        SB=$t/bench/scene_bench
        stamp "ncu per kernel, split_merge steps 1200-1210 and high_res 1500-1505, $t"
        ncu_times ncu_sm_$(basename $t).txt $SM 1200 10 | grep -A1 team_kernel | head -24
        ncu_times ncu_hr_$(basename $t).txt $HR 1500 5 | grep -A1 team_kernel | head -12
      done
      SB=$B/bench/scene_bench
    fi
    quick_or_ctest
  elif [ "$MODE" = grid ]; then
    # 31st session: the team launches' grid (SPH_TEAM_GRID, read at run time): 16 blocks
    # per SM with a grid-stride loop beyond (the default until the 32nd session, which
    # made "want" the default on this mode's figures), the blocks an SM holds
    # ("resident"), one thread per lane and particle ("want"), or any count in GL; and the
    # ticket dispatch build (SPH_TEAM_DISPATCH=1): its parity tests, four scenes twice;
    # then (QUICK=0) every target and ctest -L gpu. The timed runs start once the variant
    # is built.
    build_variants dt SPH_TEAM_DISPATCH 1 "scene_bench test_gpu_parity"
    stamp "parity tests (row bits, groups) with SPH_TEAM_GRID=want"
    SPH_TEAM_GRID=want $B/tests/test_gpu_parity --gtest_filter='*RowBits*:*TeamGroups*:*DamBreakSmall*' 2>&1 |
      grep -E "^\[  (PASSED|FAILED)|Failure|tests ran" | head -24
    wait  # no timing while the variant compiles
    stamp "variant built"
    if [ -x $B-dt1/tests/test_gpu_parity ]; then
      timeout 100 $B-dt1/tests/test_gpu_parity --gtest_filter='*RowBits*:*TeamGroups*:*DamBreakSmall*:*TeamOrder*' 2>&1 |
        grep -E "^\[  (PASSED|FAILED)|Failure|tests ran" | head -24
    fi
    GL=${GL:-16 resident want}
    for rep in 1 2; do
      for g in $GL; do
        stamp "SPH_TEAM_GRID=$g, round $rep"
        SPH_TEAM_GRID=$g run $HR $M
        SPH_TEAM_GRID=$g run $HR $W
        [ $rep = 1 ] && { SPH_TEAM_GRID=$g run $SM $W; SPH_TEAM_GRID=$g run $LR $W; }
      done
    done
    grid_runs() { run $HR $M; run $HR $W; run $SM $W; run $LR $W; }
    time_builds "$B-dt1" grid_runs
    if command -v ncu > /dev/null && [ -n "${NCU:-}" ]; then
      for g in 16 want; do
        stamp "ncu per kernel, 4M steps 20-22, SPH_TEAM_GRID=$g"
        SPH_TEAM_GRID=$g ncu_times ncu_4m_$g.txt $HR 20 2 --set resolution.target_count=4000000 --set time.dt=0.0004 |
          grep -A1 -E "team_kernel|generic_kernel_dev" | head -30
      done
    fi
    quick_or_ctest
  elif [ "$MODE" = split ]; then
    # 32nd session: performance.lane_split "rows" (a team's lanes take whole rows, not
    # every T-th candidate of each row) with level-0 search cells of h_L and h_L / 2, which
    # bench/adaptive_model puts at 0.73 of split_merge's warp iterations: the parity
    # test (its lane_split tuning among them), whole runs of the adaptive scenes, low_res
    # and dam_break_pillar (two rounds), then the paper's list with both set (its quality
    # against the defaults' list, bench/RESULTS.md, 32nd session).
    stamp "parity test"
    timeout 120 $B/tests/test_gpu_parity --gtest_filter='*DamBreakSmall*' 2>&1 | grep -E "^\[  (PASSED|FAILED)|Failure|parity after|tests ran" | head -12
    LS="--set performance.lane_split"
    CH="--set performance.cells_per_h"
    for rep in 1 2; do
      stamp "whole runs, round $rep"
      for sc in $SM scenes/paper/split_only.toml $LR scenes/dam_break_pillar.toml; do
        run $sc $W $CH=1 $LS='"candidates"'
        run $sc $W $CH=1 $LS='"rows"'
        run $sc $W $CH=2 $LS='"candidates"'
        run $sc $W $CH=2 $LS='"rows"'  # the defaults since the 33rd session
      done
    done
    if [ -x $B/bench/ablation ] || cmake --build $B -j 16 --target ablation > "$LOGD/build_ablation.log" 2>&1; then
      stamp "the paper's list with lane_split rows and cells_per_h 2"
      bash bench/gpu_ablation.sh $B --set performance.lane_split='"rows"' --set performance.cells_per_h=2 2>&1 | tail -22
    fi
    quick_or_ctest
  elif [ "$MODE" = auto ]; then
    # 33rd session: cells_per_h and lane_split "auto" (cells of h_L / 2 and whole rows per
    # lane on the CUDA backend). The whole parity suite, then whole runs of high_res (whose
    # ablation run with lane_split "rows" and cells_per_h 2 set took 1.17 ms/step in MODE=split,
    # twice its 0.52), the adaptive scenes and low_res with the new and the old defaults (two
    # rounds), the 4M scene, the paper's list with the defaults, ctest -L gpu.
    stamp "parity suite"
    timeout 200 $B/tests/test_gpu_parity 2>&1 | grep -E "^\[  (PASSED|FAILED)|Failure|tests ran" | head -12
    OLD="--set performance.lane_split=\"candidates\" --set performance.cells_per_h=1"
    for rep in 1 2; do
      stamp "whole runs, round $rep"
      run $HR $W
      run $HR $W --set performance.lane_split='"candidates"'
      run $HR $W --set performance.lane_split='"rows"' --set performance.cells_per_h=2
      for sc in $SM scenes/paper/split_only.toml $LR; do
        run $sc $W
        run $sc $W $OLD
      done
    done
    stamp "4M"
    run $HR $M
    run $HR $M --set performance.lane_split='"candidates"'
    stamp "the paper's list with the defaults"
    bash bench/gpu_ablation.sh $B 2>&1 | tail -26
    quick_or_ctest
  elif [ "$MODE" = ab ]; then
    # 34th session: this tree (built above) against a copy with the patches of AB applied,
    # built side by side in $LOGD/ab_tree (scene_bench only). Then the defaults' checks.
    rm -rf "$LOGD/ab_tree" && mkdir -p "$LOGD/ab_tree" &&
      tar -c --exclude='./build*' --exclude='./.git' . | tar -x -C "$LOGD/ab_tree" || exit 1
    for p in $AB; do
      (cd "$LOGD/ab_tree" && { git apply "$OLDPWD/$p" 2> /dev/null || patch -p1 -s < "$OLDPWD/$p"; }) ||
        { echo "patch $p does not apply"; exit 1; }
      echo "applied $p"
    done
    (cmake -S "$LOGD/ab_tree" -B $B-ab $DEVICE_CMAKE_ARGS -DCMAKE_BUILD_TYPE=Release > "$LOGD/cmake_ab.log" 2>&1 &&
       cmake --build $B-ab -j ${VJ:-8} --target scene_bench > "$LOGD/build_ab.log" 2>&1 || echo "build ab failed") &
    stamp "parity suite (while the variant builds)"
    timeout 200 $B/tests/test_gpu_parity 2>&1 | grep -E "^\[  (PASSED|FAILED)|Failure|tests ran" | head -12
    wait
    stamp "variant built"
    ab_runs() {
      local sc
      for sc in $HR $SM scenes/paper/split_only.toml $LR; do run $sc $W; done
    }
    time_builds "$B $B-ab" ab_runs
    # 35th session: lanes per particle under whole rows per lane (the 22nd session's sweep
    # ran with lane_split "candidates": 2 lost, 8 tied 4); heavy_lanes 8 on top of 4.
    stamp "lanes per particle with rows"
    for sc in $SM $LR; do
      for n in 2 8; do run $sc $W --set performance.lanes_per_particle=$n; done
    done
    run $SM $W --set performance.heavy_lanes=8
    if command -v ncu > /dev/null; then
      stamp "ncu per kernel, split_merge steps 1000-1019"
      ncu_times ncu_split_merge_ab.txt $SM 1000 20
    fi
    stamp "4M"
    run $HR $M
    stamp "the paper's list with the defaults"
    bash bench/gpu_ablation.sh $B 2>&1 | tail -26
    quick_or_ctest
  elif [ "$MODE" = pdl ]; then
    # 36th session: the default build (SPH_PDL=1, programmatic dependent launch inside the
    # step's graph, core/exec/cuda_exec.cuh) against SPH_PDL=0 built beside it: the
    # variant's parity suite, then whole runs of the paper's scenes and the 4M column with
    # both, two rounds. (The 36th session's call built 1 beside a default of 0.)
    build_variants pdl SPH_PDL 0 "scene_bench test_gpu_parity"
    wait
    stamp "variant built; its parity suite"
    timeout 200 $B-pdl0/tests/test_gpu_parity 2>&1 | grep -E "^\[  (PASSED|FAILED)|Failure|tests ran" | head -12
    pdl_runs() {
      local sc
      for sc in $HR $SM $LR; do run $sc $W; done
      [ $1 = 1 ] && run $HR $M
    }
    time_builds "$B $B-pdl0" pdl_runs
  elif [ "$MODE" = fast ]; then
    # 36th session: the default build (SPINDRIFT_CUDA_FAST_MATH: approximate square roots
    # and divisions, denormals flushed) against one with IEEE arithmetic
    # (-DSPINDRIFT_CUDA_FAST_MATH=OFF, built beside it): the parity suite of each (CPU
    # against GPU within the stated tolerances), then whole runs of the paper's scenes and
    # the 4M column with both, two rounds. (The 36th session's call built the IEEE tree as
    # the default and the fast one with -DCMAKE_CUDA_FLAGS.)
    wait  # the variant's build, started with the default one
    for t in $B $B-ieee; do
      stamp "$t: parity suite"
      [ -x $t/tests/test_gpu_parity ] || { echo "$t: no test_gpu_parity (its build failed)"; continue; }
      timeout 200 $t/tests/test_gpu_parity 2>&1 | grep -E "^\[  (PASSED|FAILED)|Failure|parity after|tests ran" | head -24
    done
    fast_runs() {
      local sc
      for sc in $HR $SM $LR; do run $sc $W; done
      [ $1 = 1 ] && run $HR $M
    }
    time_builds "$B $B-ieee" fast_runs
  elif [ "$MODE" = final ]; then
    # 36th session: the defaults (programmatic dependent launch, fast CUDA math) once
    # through: the parity suite, whole runs of the paper's scenes (two rounds) and the 4M
    # column, ncu per kernel of high_res's steps 1500-1509, the paper's list, ctest -L gpu.
    stamp "parity suite"
    timeout 200 $B/tests/test_gpu_parity 2>&1 | grep -E "^\[  (PASSED|FAILED)|Failure|parity after|tests ran" | head -24
    for rep in 1 2; do
      stamp "whole runs, round $rep"
      for sc in $HR $SM scenes/paper/split_only.toml $LR; do run $sc $W; done
    done
    stamp "4M"
    run $HR $M
    if command -v ncu > /dev/null; then
      # high_res's steps 1500-1509 per kernel are among them (until the 39th session a
      # separate times-only ncu run with the caches flushed, ncu_high_res_final.txt).
      stamp "per kernel against the card's ceilings"
      ceilings
    fi
    if [ -x $B/bench/ablation ] || cmake --build $B -j 16 --target ablation > "$LOGD/build_ablation.log" 2>&1; then
      stamp "the paper's list with the defaults"
      bash bench/gpu_ablation.sh $B 2>&1 | tail -26
    fi
    quick_or_ctest
  elif [ "$MODE" = ceilings ]; then
    # 39th session: only issue 8's per-kernel table (the copy ceiling, ncu of high_res,
    # split_merge and low_res; bench/ncu_table.py), for a short call.
    stamp "per kernel against the card's ceilings"
    ceilings
    stamp "done"
  elif [ "$MODE" = defaults ]; then
    # 39th session: a change of defaults in one short call (about 170 s on a fresh H100):
    # ctest -L gpu first (the parity suite among it), then whole runs of the paper's
    # scenes and dam_break_pillar (two rounds), the 4M column and the paper's list.
    stamp "ctest -L gpu"
    timeout 200 ctest --test-dir $B -L gpu 2>&1 | grep -E "Failed|\*\*\*|tests passed|tests failed" | head -30
    for rep in 1 2; do
      stamp "whole runs, round $rep"
      for sc in $HR $SM scenes/paper/split_only.toml $LR scenes/dam_break_pillar.toml; do run $sc $W; done
    done
    stamp "4M"
    run $HR $M
    stamp "the paper's list with the defaults"
    bash bench/gpu_ablation.sh $B 2>&1 | tail -26
    stamp "done"
  elif [ "$MODE" = multirate ]; then
    # 40th session: adaptivity.multi_rate (level-0 particles in state default step 2 dt
    # every second step; the second step keeps the first one's sort). ctest -L gpu (its
    # parity test among it), whole runs of high_res, the two split scenes without and with
    # it, low_res (two rounds), the paper's list (rows multi_rate), then ncu's per-kernel
    # table of split_merge's late steps with it (both kinds of step).
    if [ "$QUICK" != 1 ]; then
      stamp "ctest -L gpu"
      timeout 240 ctest --test-dir $B -L gpu 2>&1 | grep -E "Failed|\*\*\*|tests passed|tests failed" | head -30
    fi
    MR="--set adaptivity.multi_rate=true"
    for rep in 1 2; do
      stamp "whole runs, round $rep"
      run $HR $W
      for sc in $SM scenes/paper/split_only.toml; do run $sc $W; run $sc $W $MR; done
      for sl in 8 32; do run $SM $W $MR --set performance.substep_lanes=$sl; done
      run $LR $W
    done
    stamp "the paper's list (CONFIGS=${CONFIGS:-bench/configs/paper.txt})"
    bash bench/gpu_ablation.sh $B 2>&1 | tail -30
    if [ "$QUICK" != 1 ] && command -v ncu > /dev/null; then
      stamp "ncu per kernel, split_merge steps 1500-1509, multi-rate"
      timeout 150 ncu --clock-control none --cache-control none --profile-from-start off \
        --print-summary per-kernel --metrics gpu__time_duration.sum,dram__bytes_read.sum,dram__bytes_write.sum,lts__t_bytes.sum \
        $SB $SM --backend cuda --warmup 1500 --steps 10 --profile --set performance.cuda_graphs=false $MR \
        > "$OUTD/ncu_ceil_split_merge_mr.txt" 2>&1 || echo "ncu: exit $?"
      python3 bench/ncu_table.py "$OUTD/ncu_ceil_split_merge_mr.txt" 2>&1 | head -16
    fi
    stamp "done"
  elif [ "$MODE" = skin ]; then
    # 41st session: the measured skin against the bound. The variant is this tree with
    # bench/variants/s41_bound_skin.patch applied (the engine before SkinPackPass), built
    # beside this build (scene_bench only, started before it, above). QUICK=1: the
    # multi-rate parity tests only, split_merge with multi_rate and high_res, one round.
    stamp "the parity suite"
    PF=; [ "$QUICK" = 1 ] && [ "${PARITY:-}" != all ] && PF="--gtest_filter=*MultiRate*:*CudaGraph*:*Checkpoint*"
    timeout 200 $B/tests/test_gpu_parity $PF 2>&1 | grep -E "^\[  (PASSED|FAILED)|Failure|tests ran" | head -12
    wait
    stamp "variant built"
    MR="--set adaptivity.multi_rate=true"
    skin_runs() {
      case "$SB" in $B-p*) run $HR $W; return ;; esac  # (the prefetch builds: high_res only)
      run $SM $W $MR
      run $HR $W
      [ "$QUICK" = 1 ] && return
      run $SM $W
      run scenes/paper/split_only.toml $W $MR
      run $LR $W
    }
    ROUNDS=1; [ "$QUICK" = 1 ] || ROUNDS=2
    PB=; for p in ${PREFETCH:-}; do PB="$PB $B-p$p"; done
    time_builds "$B $B-ab$PB" skin_runs
    if [ "${ABLATION:-1}" = 1 ]; then  # (ABLATION=0: not the list)
      stamp "the short ablation list (bench/configs/multi_rate.txt), this build"
      CONFIGS=bench/configs/multi_rate.txt bash bench/gpu_ablation.sh $B 2>&1 | tail -30
    fi
    quick_or_ctest
  elif [ "$MODE" = lists ]; then
    # 39th session: the small scenes' floor. Neighbour lists with several lanes (each lane
    # keeps slots / lanes of its own) and the row bits at one lane on low_res, lists on
    # split_merge, high_res as the reference, two rounds (settings only, one build).
    # LISTS=2 (the second call): 16, 24 and 32 slots per lane on low_res (4 lanes),
    # split_merge and split_only (8 lanes) and dam_break_pillar, and lanes 8 with lists.
    P=--set
    for rep in 1 2; do
      stamp "whole runs, round $rep"
      run $HR $W
      if [ "${LISTS:-1}" = 2 ]; then
        for sc in $LR scenes/dam_break_pillar.toml; do
          run $sc $W
          for n in 64 96 128; do run $sc $W $P performance.neighbor_list=$n; done
          run $sc $W $P performance.lanes_per_particle=8 $P performance.neighbor_list=128
        done
        for sc in $SM scenes/paper/split_only.toml; do
          run $sc $W
          for n in 128 192 256; do run $sc $W $P performance.neighbor_list=$n; done
        done
        run $SM $W $P performance.lanes_per_particle=4 $P performance.neighbor_list=64
        run $SM $W $P performance.lanes_per_particle=16 $P performance.neighbor_list=256
      else
        run $LR $W
        for n in 32 64; do run $LR $W $P performance.neighbor_list=$n; done
        run $LR $W $P performance.lanes_per_particle=8 $P performance.neighbor_list=64
        run $LR $W $P performance.lanes_per_particle=2 $P performance.neighbor_list=32
        run $LR $W $P performance.lanes_per_particle=1 $P performance.neighbor_list='"row_bits"'
        run $SM $W
        for n in 64 128; do run $SM $W $P performance.neighbor_list=$n; done
      fi
    done
  elif [ "$MODE" = retune ]; then
    # 36th session: the scene-level choices again under fast math and PDL (settings only,
    # one build): lanes, cells_per_h, team groups and order, the row bits, two rounds.
    P=--set
    for rep in 1 2; do
      stamp "whole runs, round $rep"
      run $HR $W
      run $HR $W $P performance.team_groups='"none"'
      run $HR $W $P performance.neighbor_list=0
      run $HR $W $P performance.cells_per_h=3
      run $SM $W
      for n in 4 16; do run $SM $W $P performance.lanes_per_particle=$n; done
      run $SM $W $P performance.cells_per_h=3
      run $SM $W $P performance.team_order='"forward"'
      run $SM $W $P performance.team_groups='"walls"'
      run $LR $W
      for n in 2 8; do run $LR $W $P performance.lanes_per_particle=$n; done
      run $LR $W $P performance.cells_per_h=3
    done
    stamp "4M"
    run $HR $M
    run $HR $M $P performance.team_groups='"none"'
  elif [ "$MODE" = clear ]; then
    # 35th session: adaptivity.split_clearance (0.5 in the paper's split scenes). The
    # parity suite, whole split_merge runs at clearances 0 to 0.6 (two rounds) with
    # high_res as the reference, the paper's list, then every target and ctest -L gpu.
    stamp "parity suite"
    timeout 200 $B/tests/test_gpu_parity 2>&1 | grep -E "^\[  (PASSED|FAILED)|Failure|tests ran" | head -12
    for rep in 1 2; do
      stamp "whole runs, round $rep"
      run $HR $W
      for c in 0 0.3 0.4 0.5 0.6; do run $SM $W --set adaptivity.split_clearance=$c; done
    done
    if [ -x $B/bench/ablation ] || cmake --build $B -j 16 --target ablation > "$LOGD/build_ablation.log" 2>&1; then
      stamp "the paper's list with the defaults"
      bash bench/gpu_ablation.sh $B 2>&1 | tail -26
    fi
    quick_or_ctest
  elif [ "$MODE" = late ]; then
    stamp "a -lineinfo build"
    cmake -S . -B $B-li $DEVICE_CMAKE_ARGS -DCMAKE_BUILD_TYPE=Release -DCMAKE_CUDA_FLAGS="-lineinfo" > "$LOGD/cmake_li.log" 2>&1 &&
      cmake --build $B-li -j 16 --target scene_bench > "$LOGD/build_li.log" 2>&1 || { echo "lineinfo build failed"; tail -20 "$LOGD/build_li.log"; exit 1; }
    SB=$B-li/bench/scene_bench
    run $HR $W
    if command -v ncu > /dev/null; then
      for st in 1500 100; do
        stamp "ncu full, density and forces of step $st"
        timeout 240 ncu --clock-control none -k regex:team_kernel --launch-skip $((2 * st)) --launch-count 2 --set full \
          --import-source yes -o "$LOGD/late$st" -f $SB $HR --backend cuda --warmup 0 --steps $((st + 5)) \
          --set performance.cuda_graphs=false > "$LOGD/ncu_late$st.log" 2>&1 || tail -5 "$LOGD/ncu_late$st.log"
        ncu -i "$LOGD/late$st.ncu-rep" --page details --print-details all > "$OUTD/late${st}_details.txt" 2>&1
        grep -E "team_kernel|Duration|Registers Per|Achieved Occupancy|Memory Throughput|Compute \(SM\)|Executed Ipc|Issue Slots Busy|No Eligible|Active Warps Per|Eligible Warps|Avg. Active Threads|Avg. Not Predicated|Branch Efficiency|Warp Cycles Per Issued|L1/TEX Hit|L2 Hit|Executed Instructions  " \
          "$OUTD/late${st}_details.txt" | sed -E 's/^(.{160}).*/\1/' | head -80
        ncu -i "$LOGD/late$st.ncu-rep" --page source --csv --print-source cuda,sass > "$LOGD/late${st}_source.csv" 2>&1
        gzip -c "$LOGD/late${st}_source.csv" > "$OUTD/late${st}_source.csv.gz"
      done
    fi
  elif [ "$MODE" = fbounds ]; then
    # SPH_FORCES_MIN_BLOCKS: the force pass's own launch bounds at one lane, the default
    # build (9) against FB (the 26th session swept 6 7 9 against 8).
    bounds_sweep f SPH_FORCES_MIN_BLOCKS "${FB:-8 10}"
  elif [ "$MODE" = bounds ]; then
    # SPH_DENSITY_MIN_BLOCKS (core/exec/cuda_exec.cuh): the density pass's own launch
    # bounds at one lane, the default build (9 since the 32nd session, 10 before) against
    # DB (the 26th session swept 10 12 16 against 8).
    # With FB set (32nd session) the force pass's bounds FB are built and timed with them.
    bounds_sweep d SPH_DENSITY_MIN_BLOCKS "${DB:-8 12}" ${FB:+f SPH_FORCES_MIN_BLOCKS "$FB"}
  elif [ "$MODE" = cells ]; then
    BC="--set performance.boundary_cells_per_h"
    for rep in 1 2; do
      stamp "whole runs, round $rep"
      for sc in $HR scenes/paper/split_merge.toml scenes/dam_break_pillar.toml; do
        run $sc $W $BC=1
        run $sc $W $BC=2
      done
      run $HR $W $BC=2 --set performance.neighbor_list=48
    done
    stamp "early and late steps of high_res"
    for c in 1 2; do
      run $HR --backend cuda --warmup 0 --steps 300 $BC=$c
      run $HR --backend cuda --warmup 1500 --steps 500 $BC=$c
      run $HR --backend cuda --warmup 1500 --steps 500 $BC=$c --set performance.boundary_skip=false
    done
    stamp "4M particles"
    run $HR $M $BC=1
    run $HR $M $BC=2
    stamp "parity tests (all)"
    $B/tests/test_gpu_parity 2>&1 | grep -E "^\[  |Failure" | head -20
  elif [ "$MODE" = skip ]; then
    stamp "parity tests (all)"
    $B/tests/test_gpu_parity 2>&1 | grep -E "^\[ |parity after|Failure|Expected|Which|actual" | head -60
    for rep in 1 2; do
      stamp "whole runs, round $rep"
      for sc in $HR scenes/paper/split_merge.toml scenes/dam_break_pillar.toml; do
        run $sc $W --set performance.boundary_skip=false
        run $sc $W
      done
      run $HR $W --set performance.neighbor_list=48
    done
    stamp "4M particles"
    run $HR $M --set performance.boundary_skip=false
    run $HR $M
    stamp "ncu"
    if command -v ncu > /dev/null; then
      for sk in true false; do
        echo "-- ncu density and forces, boundary_skip=$sk"
        timeout 120 ncu --clock-control none -k regex:'team_kernel' --launch-skip 200 --launch-count 2 \
          --section LaunchStats --section Occupancy --section SpeedOfLight \
          $SB $HR --backend cuda --warmup 0 --steps 150 --set performance.boundary_skip=$sk \
          --set performance.cuda_graphs=false 2>&1 |
          grep -E "team_kernel|Duration|Registers Per|Achieved Occupancy|Memory Throughput|Compute \(SM\)" | head -20
      done
    fi
  else
    stamp "parity tests"
    $B/tests/test_gpu_parity --gtest_filter='*Staged*:*DamBreakSmall*:*NeighborList*' 2>&1 | grep -E "^\[ |parity after|Failure|Expected|Which|actual" | head -40
    for rep in 1 2; do
      stamp "high_res whole runs, round $rep"
      run $HR $W
      run $HR $W --set performance.staged_search=true
      run $HR $W --set performance.staged_search=true --set performance.neighbor_list=48
      run $HR $W --set performance.neighbor_list=48
    done
    stamp "capacities"
    for cap in 2048 4096; do run $HR $W --set performance.staged_search=true --set performance.staged_capacity=$cap; done
    stamp "4M particles"
    run $HR $M
    run $HR $M --set performance.staged_search=true
    run $HR $M --set performance.staged_search=true --set performance.staged_capacity=8192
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
  fi
  stamp done
} 2>&1 | tee "$LOG"
