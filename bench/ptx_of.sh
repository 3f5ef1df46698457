#!/usr/bin/env bash
# The PTX (sm_90) of core/sim/world_cuda.cu, the translation unit of every CUDA pass, as the
# build folder BUILD compiles it, into OUT (about 70 s on a 2-core machine, no GPU needed).
# With SRC, a tree of another commit (`git archive SHA | tar -x -C SRC`), its source is
# compiled with the same command instead. Compare two with bench/ptx_diff.py: a change of
# the neighbour walk that leaves the one-lane kernels' PTX alone cannot slow them down by
# a change of code layout (bench/RESULTS.md, 33rd session).
#   bash bench/ptx_of.sh build /tmp/new.ptx
#   bash bench/ptx_of.sh build /tmp/old.ptx /tmp/tree_d6f6260
set -euo pipefail
[ $# -ge 2 ] || { echo "usage: bench/ptx_of.sh BUILD OUT.ptx [SRC]" >&2; exit 2; }
BUILD=$1 OUT=$(realpath -m "$2") ROOT=$(cd "$(dirname "$0")/.." && pwd) SRC=${3:-}
[ -f "$BUILD/build.ninja" ] || { echo "$BUILD is not a Ninja build folder (cmake -G Ninja)" >&2; exit 2; }
cmd=$(ninja -C "$BUILD" -t commands | grep -E "nvcc.* -x cu -c .*/core/sim/world_cuda\.cu" | head -1)
[ -n "$cmd" ] || { echo "no nvcc command for core/sim/world_cuda.cu in $BUILD (is the CUDA backend on?)" >&2; exit 2; }
cmd=$(sed -E -e 's/--generate-code=[^ ]*//g' -e 's/ -MD -MT [^ ]* -MF [^ ]*//' -e 's/ -c / /' -e 's/ -o [^ ]*//' <<< "$cmd")
if [ -n "$SRC" ]; then
  SRC=$(realpath "$SRC")
  [ -f "$SRC/core/sim/world_cuda.cu" ] || { echo "$SRC has no core/sim/world_cuda.cu" >&2; exit 2; }
  cmd=${cmd//-I$ROOT /-I$SRC }
  cmd=${cmd//$ROOT\/core\/sim\/world_cuda.cu/$SRC/core/sim/world_cuda.cu}
fi
cd "$BUILD"
eval "$cmd -ptx -arch=sm_90 -o '$OUT'"
echo "wrote $OUT ($(grep -c '^\.visible \.entry\|^\.entry' "$OUT") kernels)"
