#!/usr/bin/env bash
# The paper's four scenarios (Section 6), 2 s simulated each, through the CLI with frame
# output off; prints wall time and final particle counts per level. Usage:
#   bash bench/paper_runs.sh BUILD_DIR [BACKEND] [more spindrift run options]
# A scenario that fails prints its error and makes the script exit non-zero at the end;
# its output directory is emptied first, so no earlier run's counts are printed for it.
set -uo pipefail
B=${1:-build}
BK=${2:-cuda}
failed=0
for s in low_res high_res split_only split_merge; do
  echo "== $s"
  out="/tmp/paper_$s"
  rm -rf "$out"
  "$B/apps/spindrift" run "scenes/paper/$s.toml" --backend "$BK" --out "$out" --progress none \
    --set output.write_frames=false "${@:3}" > "$out.log" 2>&1
  rc=$?
  tail -4 "$out.log"
  if [ $rc -ne 0 ]; then
    echo "FAILED: $s (exit $rc; full log in $out.log)"
    failed=1
    continue
  fi
  awk -F, 'END{print "final: time "$1", level0 "$4", level1 "$5", splits "$8", merges "$9", mean density error "$14}' "$out/stats.csv"
done
exit $failed
