#!/usr/bin/env bash
# The README's test command: install what is needed, then build and pass, stopping at the first
# failure:
#   default  RelWithDebInfo, everything: unit, stress, SciPy, app, example, bench smoke,
#            consumer and format tests;
#   asan     AddressSanitizer + UBSan of the unit tests and the apps the app tests run
#            (no benches, examples, consumer or format: they have no code of their own to check);
#   tsan     ThreadSanitizer of the threaded tests only (label threads);
#   fuzz     every libFuzzer target for SCRUBPLAN_FUZZ_SECONDS (default 15) s, 2 at a time
#            (scripts/fuzz.sh: its own clang-14 build; ≈ 5 min on 2 cores, docs/RELIABILITY.md).
# Prints the wall time of every configure, build and test step, and a summary at the end.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/install-deps.sh

summary=()
step() {  # step NAME COMMAND...: run and time one step; a failure ends the script
  local name=$1 t0 rc=0
  shift
  t0=$(date +%s)
  "$@" || rc=$?
  summary+=("$(printf '%-16s %5d s' "${name}" $(($(date +%s) - t0)))")
  if [ "${rc}" -ne 0 ]; then
    summary[-1]+=" FAILED (exit ${rc})"
    exit "${rc}"
  fi
}
quiet() { "$@" >/dev/null; }
report() {
  echo "=== scrubplan: wall times"
  printf '  %s\n' "${summary[@]}"
}
trap report EXIT

start=$(date +%s)
for preset in default asan tsan; do
  echo "=== scrubplan: ${preset} build and tests"
  step "${preset} configure" quiet cmake --preset "${preset}"
  step "${preset} build" cmake --build --preset "${preset}"
  step "${preset} test" ctest --preset "${preset}"
done
echo "=== scrubplan: fuzz (configure, build, every target for ${SCRUBPLAN_FUZZ_SECONDS:-15} s)"
step "fuzz" bash scripts/fuzz.sh "${SCRUBPLAN_FUZZ_SECONDS:-15}"
summary+=("$(printf '%-16s %5d s' total $(($(date +%s) - start)))")
