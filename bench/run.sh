#!/usr/bin/env bash
# bench/run.sh — regenerate every figure of docs/PERFORMANCE.md with one command.
#
#   bench/run.sh [BUILD_DIR] [OUT_DIR]
#
# Builds scrubplan-bench in Release (CMake's -O3 -DNDEBUG; set SCRUBPLAN_RELEASE_FLAGS, e.g.
# "-O2 -DNDEBUG", to override) into BUILD_DIR (default build-bench), then in OUT_DIR (default
# BUILD_DIR/bench-results):
#   machine.txt                 CPU model, cores, compiler, load
#   bench.txt / bench.json      scrubplan-bench, 5 repetitions, aggregates only
#   scipy.txt / scipy.json      bench/scipy_fit.py (Debian's python3-scipy)
#   bench_notrim.* scipy_notrim.*  the fits again with glibc's heap trimming off (diagnostic:
#                               separates page-fault cost from compute; skip with NOTRIM=0)
#   summary.md                  the tables (bench/summarize.py)
#   streaming.md                the Streaming tables (bench/summarize_streaming.py: queues, time
#                               to first command, period jitter with a busy core)
# Other knobs: REPS (default 5), BENCH_FILTER (a --benchmark_filter regex), PYTHON (an
# interpreter with scipy; default /usr/bin/python3), SCRUBPLAN_SOURCE_ID (names the source in
# machine.txt when it is not a git checkout, e.g. an exported snapshot of a commit).
# Takes about 20 minutes on a 2-core machine (the jitter runs take ~1.5 min a repetition); run it
# on an otherwise idle machine.
set -euo pipefail

here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
root="$(dirname "$here")"
build="$(realpath -m "${1:-$root/build-bench}")"
out="$(realpath -m "${2:-$build/bench-results}")"
reps="${REPS:-5}"
py="${PYTHON:-/usr/bin/python3}"
notrim_env="glibc.malloc.trim_threshold=268435456:glibc.malloc.mmap_threshold=33554432"

cfg=(-DCMAKE_BUILD_TYPE=Release -DSCRUBPLAN_BUILD_TESTS=OFF -DSCRUBPLAN_BUILD_EXAMPLES=OFF
     -DSCRUBPLAN_BUILD_APPS=OFF -DSCRUBPLAN_BUILD_BENCH=ON)
if [[ -n "${SCRUBPLAN_RELEASE_FLAGS:-}" ]]; then
  cfg+=("-DCMAKE_CXX_FLAGS_RELEASE=${SCRUBPLAN_RELEASE_FLAGS}")
fi
cmake -S "$root" -B "$build" "${cfg[@]}" >/dev/null
cmake --build "$build" -j2 --target scrubplan-bench
bin="$build/bench/scrubplan-bench"

mkdir -p "$out"
{
  echo "date: $(date -u +%FT%TZ)"
  lscpu | grep -E '^(Model name|CPU\(s\)|Thread\(s\) per core|Core\(s\) per socket|L[123])'
  for c in LEVEL1_DCACHE_SIZE LEVEL2_CACHE_SIZE LEVEL3_CACHE_SIZE; do echo "$c: $(getconf "$c" 2>/dev/null)"; done
  echo "THP: $(cat /sys/kernel/mm/transparent_hugepage/enabled 2>/dev/null)"
  g++ --version | head -1
  echo "CMAKE_CXX_FLAGS_RELEASE: $(grep -E '^CMAKE_CXX_FLAGS_RELEASE:' "$build/CMakeCache.txt" | cut -d= -f2-)"
  if git -C "$root" rev-parse --git-dir >/dev/null 2>&1; then
    if git -C "$root" diff --quiet HEAD -- include; then
      echo "source: $(git -C "$root" rev-parse --short HEAD) (include/ clean)"
    else
      echo "source: $(git -C "$root" rev-parse --short HEAD) + uncommitted include/ changes:" \
        "$(git -C "$root" diff --stat HEAD -- include | tail -1)"
    fi
  else
    echo "source: not a git checkout (${SCRUBPLAN_SOURCE_ID:-set SCRUBPLAN_SOURCE_ID to name it})"
  fi
  echo "uptime: $(uptime)"
} | tee "$out/machine.txt"

filter=()
if [[ -n "${BENCH_FILTER:-}" ]]; then
  filter=("--benchmark_filter=${BENCH_FILTER}")
fi
"$bin" "${filter[@]}" --benchmark_repetitions="$reps" --benchmark_report_aggregates_only=true \
  --benchmark_out="$out/bench.json" --benchmark_out_format=json | tee "$out/bench.txt"

"$py" "$here/scipy_fit.py" --json "$out/scipy.json" | tee "$out/scipy.txt"

if [[ "${NOTRIM:-1}" != 0 ]]; then
  GLIBC_TUNABLES="$notrim_env" "$bin" --benchmark_filter='^BM_Fit/scrubplan/' \
    --benchmark_repetitions="$reps" --benchmark_report_aggregates_only=true \
    --benchmark_out="$out/bench_notrim.json" --benchmark_out_format=json | tee "$out/bench_notrim.txt"
  GLIBC_TUNABLES="$notrim_env" "$py" "$here/scipy_fit.py" --no-eval --json "$out/scipy_notrim.json" \
    | tee "$out/scipy_notrim.txt"
fi

python3 "$here/summarize.py" "$out" | tee "$out/summary.md"
python3 "$here/summarize_streaming.py" "$out/bench.json" | tee "$out/streaming.md"
echo "results in $out"
