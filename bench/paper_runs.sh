#!/usr/bin/env bash
# The paper's four scenarios (Section 6), 2 s simulated each, through the CLI with frame
# output off; prints wall time and final particle counts per level. Usage:
#   bash bench/paper_runs.sh BUILD_DIR [BACKEND]
set -uo pipefail
B=${1:-build}
BK=${2:-cuda}
for s in low_res high_res split_only split_merge; do
  echo "== $s"
  "$B/apps/spindrift" run "scenes/paper/$s.toml" --backend "$BK" --out "/tmp/paper_$s" --progress none \
    --set output.write_frames=false "${@:3}" 2>&1 | tail -4
  awk -F, 'END{print "final: time "$1", level0 "$4", level1 "$5", splits "$8", merges "$9", mean density error "$14}' "/tmp/paper_$s/stats.csv"
done
