#!/usr/bin/env bash
# 33rd session: which commit made high_res's density pass 3.7 times slower (one call).
source .device/prelude.sh > /dev/null
nvidia-smi --query-gpu=name,driver_version --format=csv,noheader
t0=$(date +%s)
for d in 1575054 d6f6260 7d4e56d head; do
  src=bisect/$d; [ $d = head ] && src=.
  tg="scene_bench"; [ $d = head ] && tg="scene_bench test_gpu_parity"
  (cmake -S $src -B /tmp/b_$d $DEVICE_CMAKE_ARGS -DCMAKE_BUILD_TYPE=Release > /tmp/cm_$d.log 2>&1 &&
     cmake --build /tmp/b_$d -j 4 --target $tg > /tmp/bl_$d.log 2>&1 || { echo "build $d failed"; tail -5 /tmp/bl_$d.log; }) &
done
wait
echo "built after $(( $(date +%s) - t0 )) s"
for r in 1 2; do
  for d in 1575054 d6f6260 7d4e56d head; do
    echo "== $d"
    /tmp/b_$d/bench/scene_bench scenes/paper/high_res.toml --backend cuda --warmup 0 --steps 2000 2>&1 | grep -E "ms/step"
  done
done
timeout 150 /tmp/b_head/tests/test_gpu_parity 2>&1 | grep -E "^\[  (PASSED|FAILED)|Failure|what|rror" | head -12
echo "done after $(( $(date +%s) - t0 )) s"
