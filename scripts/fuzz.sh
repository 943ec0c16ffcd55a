#!/usr/bin/env bash
# Builds the libFuzzer targets (the `fuzz` preset: clang-14, ASan + UBSan) and runs each for a
# bounded time, FUZZ_JOBS (default 2) at a time:
#   scripts/fuzz.sh [SECONDS_PER_TARGET [TARGET...]]      (default 15 s, every target)
# Each target first replays its seeds in full (data/'s real files and the generated small ones,
# build/fuzz/fuzz/seeds/<name>, plus fuzz/corpus/<name>), then fuzzes with the inputs it finds
# kept in build/fuzz/corpus/<name> (so later runs start from them). Prints per target the
# executions, their rate, the corpus size and the coverage; exits 1 if any target crashed, leaked,
# broke an invariant or ran out of its limits (the input is kept in build/fuzz/artifacts/).
# Limits per input: FUZZ_MAX_LEN bytes (default 65536; the full-size seeds are still replayed
# whole), FUZZ_RSS_MB (default 2048, also the malloc limit), 10 s. FUZZ_RUNS=N ends each target
# after N executions as well (whichever comes first: the records of docs/RELIABILITY.md).
set -euo pipefail
cd "$(dirname "$0")/.."
seconds=${1:-15}
shift || true
jobs=${FUZZ_JOBS:-2}
max_len=${FUZZ_MAX_LEN:-65536}
rss_mb=${FUZZ_RSS_MB:-2048}
timeout=${FUZZ_TIMEOUT:-10}
runs=()
[ -n "${FUZZ_RUNS:-}" ] && runs=(-runs="${FUZZ_RUNS}")
build=build/fuzz
targets=("$@")
if [ ${#targets[@]} -eq 0 ]; then
  targets=(pcd ply obj png tiff intrinsics urdf pose_json hand_eye_json trajectory_csv
    setpoint_csv points_csv spline_json exec_log decode framing sim realtime_push)
fi

cmake --preset fuzz >/dev/null
cmake --build --preset fuzz
mkdir -p "${build}/artifacts" "${build}/logs"
export ASAN_OPTIONS=${ASAN_OPTIONS:-detect_leaks=1:abort_on_error=1}
export UBSAN_OPTIONS=${UBSAN_OPTIONS:-print_stacktrace=1:halt_on_error=1}

run_one() {  # run_one NAME: replay the seeds, then fuzz; the exit code goes to logs/NAME.rc
  local name=$1 bin="${build}/fuzz/fuzz_$1" log="${build}/logs/$1.log" rc=0
  local seeds=()
  [ -d "${build}/fuzz/seeds/${name}" ] && seeds+=("${build}/fuzz/seeds/${name}")
  [ -d "fuzz/corpus/${name}" ] && seeds+=("fuzz/corpus/${name}")
  mkdir -p "${build}/corpus/${name}"
  {
    find "${seeds[@]}" -type f -print0 | xargs -0 -r "${bin}" -rss_limit_mb="${rss_mb}" \
      -malloc_limit_mb="${rss_mb}" -timeout="${timeout}" && \
    "${bin}" -max_total_time="${seconds}" -max_len="${max_len}" -rss_limit_mb="${rss_mb}" \
      -malloc_limit_mb="${rss_mb}" -timeout="${timeout}" -print_final_stats=1 "${runs[@]}" \
      -artifact_prefix="${build}/artifacts/${name}-" "${build}/corpus/${name}" "${seeds[@]}"
  } >"${log}" 2>&1 || rc=$?
  echo "${rc}" >"${build}/logs/${name}.rc"
}

t0=$(date +%s)
running=0
for name in "${targets[@]}"; do
  if [ "${running}" -ge "${jobs}" ]; then
    wait -n || true
    running=$((running - 1))
  fi
  run_one "${name}" &
  running=$((running + 1))
done
wait || true

failed=0
printf '%-16s %12s %10s %8s %8s %s\n' target executions exec/s corpus cov result
for name in "${targets[@]}"; do
  log="${build}/logs/${name}.log"
  rc=$(cat "${build}/logs/${name}.rc")
  execs=$(sed -n 's/^stat::number_of_executed_units: *//p' "${log}" | tail -1)
  rate=$(sed -n 's/^stat::average_exec_per_sec: *//p' "${log}" | tail -1)
  cov=$(grep -o 'cov: [0-9]*' "${log}" | tail -1 | cut -d' ' -f2)
  corpus=$(find "${build}/corpus/${name}" -type f | wc -l)
  result=ok
  if [ "${rc}" -ne 0 ]; then
    result="FAILED (exit ${rc}; log ${log})"
    failed=1
  fi
  printf '%-16s %12s %10s %8s %8s %s\n' "${name}" "${execs:-?}" "${rate:-?}" "${corpus}" \
    "${cov:-?}" "${result}"
done
echo "fuzz: ${#targets[@]} targets x ${seconds} s, ${jobs} at a time: $(($(date +%s) - t0)) s"
if [ "${failed}" -ne 0 ]; then
  for name in "${targets[@]}"; do
    if [ "$(cat "${build}/logs/${name}.rc")" -ne 0 ]; then
      echo "=== ${name}: ${build}/logs/${name}.log (tail)"
      tail -40 "${build}/logs/${name}.log"
    fi
  done
  exit 1
fi
