#!/usr/bin/env bash
# Builds the libFuzzer target over the scene loader and the --set parser with clang++
# (ASan + UBSan) and runs it on a corpus seeded from scenes/ (issue 9).
#   scripts/fuzz.sh [SECONDS] [extra libFuzzer flags...]   (default 60 s)
# Build and corpus live in build-fuzz/ (FUZZ_DIR overrides). Exits non-zero on a crash,
# a hang (-timeout), a leak or a sanitizer report; the reproducer is in $FUZZ_DIR/artifacts.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
secs="${1:-60}"
shift || true
dir="${FUZZ_DIR:-build-fuzz}"
cxx="${CXX_FUZZ:-clang++}"
command -v "$cxx" >/dev/null || { echo "fuzz: $cxx not found (apt-get install clang)" >&2; exit 1; }
mkdir -p "$dir/corpus" "$dir/artifacts"
bin="$dir/fuzz_scene"
srcs=(fuzz/fuzz_scene.cpp core/config/params.cpp core/config/scene.cpp)
if [ ! -x "$bin" ] || [ -n "$(find "${srcs[@]}" core/config/*.h core/base/error.h -newer "$bin" -print -quit)" ]; then
  echo "fuzz: building $bin"
  # TOML_ASSERT off as in the release build (NDEBUG): toml++ 3.3.0 asserts on "[#" in
  # parse_key and then reports a clean syntax error, which is what the program does.
  "$cxx" -std=c++20 -O1 -g -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=undefined \
    '-DTOML_ASSERT(expr)=((void)0)' -I. "${srcs[@]}" -o "$bin"
fi
# Seed corpus: every scene in the repository, and each with a few --set overrides
# (TOML text, a NUL byte, then newline-separated assignments).
i=0
while IFS= read -r -d '' f; do
  cp "$f" "$dir/corpus/seed_$i.toml"
  { cat "$f"; printf '\0physics.rho0=998\ntime.end=0.5\nfluid[0].velocity=[1,0,0]\nguards.speed_limit=3'; } \
    > "$dir/corpus/seed_${i}_set"
  i=$((i + 1))
done < <(find scenes -name '*.toml' -print0 | sort -z)
# Regression first: every reproducer of an earlier finding must now run clean.
for f in fuzz/findings/*.bin; do
  [ -e "$f" ] || continue
  "$bin" "$f" > "$dir/regression.log" 2>&1 || { cat "$dir/regression.log"; echo "fuzz: $f fails again" >&2; exit 1; }
done
echo "fuzz: $i seed scenes; running for ${secs}s"
run_bin="$bin"
[[ "$bin" = /* ]] || run_bin="./$bin"
"$run_bin" "$dir/corpus" -max_total_time="$secs" -timeout=10 -rss_limit_mb=2048 -max_len=16384 \
  -artifact_prefix="$dir/artifacts/" -print_final_stats=1 "$@"
