#!/usr/bin/env bash
# The full ablation (issue 7) on an already built tree: every configuration of
# bench/configs/paper.txt, 2 s simulated, on the CUDA backend, quality at 0.5, 0.75, 1.0 s.
# Builds nothing. Usage (from the repository root):
#   bash bench/gpu_ablation.sh BUILD_DIR [extra bench/ablation options...]
# CONFIGS=FILE runs another list (bench/configs/paper_core.txt: high_res and the two split
# scenes only, for a short device budget).
# Output goes to $OUT/ablation when OUT is set, else /tmp/ablation_out; the console
# summary is also in ablation.log there. docs/benchmarks.md explains the columns.
set -uo pipefail
B=${1:?usage: bash bench/gpu_ablation.sh BUILD_DIR [options]}
shift
BIN="$B/bench/ablation"
[ -x "$BIN" ] || { echo "gpu_ablation.sh: $BIN not found; build the 'ablation' target in $B first" >&2; exit 2; }
DEST=${OUT:+$OUT/ablation}
DEST=${DEST:-/tmp/ablation_out}
mkdir -p "$DEST"
command -v nvidia-smi > /dev/null && nvidia-smi --query-gpu=name,driver_version --format=csv,noheader | tee "$DEST/card.txt"
git rev-parse --short HEAD 2> /dev/null | tee "$DEST/commit.txt"
"$BIN" --configs "${CONFIGS:-bench/configs/paper.txt}" --backend cuda --end 2.0 --times 0.5,0.75,1.0 --out "$DEST" "$@" \
  2>&1 | tee "$DEST/ablation.log"
rc=${PIPESTATUS[0]}
# The per-configuration frames are large (HDF5 of up to 280k particles); keep the CSVs only.
find "$DEST/configs" -name '*.h5' -delete 2> /dev/null
echo "gpu_ablation.sh: exit $rc, outputs in $DEST (ablation.csv, wall_vs_sim.png, frames_grid.png)"
exit "$rc"
