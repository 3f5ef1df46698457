#!/usr/bin/env bash
# One call on the GPU machine: build, GPU tests, render tests on the NVIDIA EGL driver,
# per-phase profile, paper scenarios.
#   source .device/prelude.sh && bash bench/gpu_run.sh
set -uo pipefail
OUTD=${OUT:-/tmp/out}
mkdir -p "$OUTD"
nvidia-smi --query-gpu=name,driver_version --format=csv,noheader
cmake -S . -B build-gpu $DEVICE_CMAKE_ARGS -DCMAKE_BUILD_TYPE=Release > "$OUTD/cmake.log" 2>&1 || { tail -30 "$OUTD/cmake.log"; exit 1; }
# -k 0: a target that fails to build does not stop the others (its tests are then missing).
cmake --build build-gpu -j 16 -- -k 0 > "$OUTD/build.log" 2>&1 || { echo "build errors:"; grep -E "error" -A3 "$OUTD/build.log" | head -30; }
[ -x build-gpu/apps/spindrift ] || exit 1
echo "== ctest -L gpu"
ctest --test-dir build-gpu -L gpu -V > "$OUTD/ctest_gpu.log" 2>&1
grep -E "tests passed|Failed|\*\*\*|Not Run|^[0-9]+: (soak|parity|blend)" "$OUTD/ctest_gpu.log" | head -40
echo "== detector cost (test_render_gpu's printed figures)"
build-gpu/tests/test_render_gpu 2>&1 | grep -vE "^\[ *(RUN|OK|-+|=+|PASSED) *\]|^Running|^Note" | head -30
echo "== compute-sanitizer on the split/merge parity test (merge kernels with atomics)"
if command -v compute-sanitizer > /dev/null; then
  for tool in memcheck racecheck; do
    timeout 150 compute-sanitizer --tool $tool --error-exitcode 9 build-gpu/tests/test_gpu_parity \
      --gtest_filter=GpuParity.SplitMergeCountsPerLevelAgree > "$OUTD/sanitizer_$tool.log" 2>&1
    echo "$tool: exit $? ($(grep -E "ERROR SUMMARY|RACECHECK SUMMARY" "$OUTD/sanitizer_$tool.log" | tail -1))"
  done
fi
echo "== render tests on the NVIDIA EGL driver"
ctest --test-dir build-gpu -R "Egl|ScreenSpace|FluidRenderer" --output-on-failure > "$OUTD/ctest_render.log" 2>&1
grep -E "tests passed|Failed|\*\*\*|warning: render|GL debug|RenderError" "$OUTD/ctest_render.log" | head -20
echo "== profile"
bash bench/gpu_profile.sh build-gpu 2>&1 | tee "$OUTD/profile.log"
echo "== paper scenarios (2 s simulated)"
bash bench/paper_runs.sh build-gpu cuda 2>&1 | tee "$OUTD/paper.log"
echo "== run-loop overhead: high_res through the CLI, checkpoints and guards on/off"
for v in "" "--set checkpoint.every_frames=0" "--set checkpoint.every_frames=0 --set guards.enabled=false"; do
  echo "-- high_res $v"
  build-gpu/apps/spindrift run scenes/paper/high_res.toml --backend cuda --out /tmp/hr --progress none \
    --set output.write_frames=false $v 2>&1 | grep -E "^wall"
done
# ABLATION_S=0 skips the ablation (when device time is short).
if [ "${ABLATION_S:-240}" -gt 0 ]; then
  echo "== ablation (issue 7), at most ${ABLATION_S:-240} s"
  timeout "${ABLATION_S:-240}" bash bench/gpu_ablation.sh build-gpu 2>&1 | tail -40
fi
# Bring back the summary files only (the per-configuration folders are too many files).
[ -d "$OUTD/ablation/configs" ] && tar czf /tmp/ablation_configs.tgz -C "$OUTD/ablation" configs && rm -rf "$OUTD/ablation/configs"
ls "$OUTD/ablation" 2>/dev/null
