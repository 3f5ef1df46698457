#!/usr/bin/env bash
# The main job: install missing build packages, build spindrift (Release; the CUDA
# backend too when nvcc is found) and run the default scene, the paper's dam break
# against a pillar, into out/dam_break_pillar. Extra arguments go to `spindrift run`,
# e.g. --backend cpu, --end 0.5, --set time.frame_rate=60.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."

bash scripts/deps.sh
cmake -S . -B build -G Ninja -DCMAKE_BUILD_TYPE=Release
cmake --build build --target spindrift
exec ./build/apps/spindrift run scenes/dam_break_pillar.toml --out out/dam_break_pillar "$@"
