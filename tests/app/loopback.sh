#!/usr/bin/env bash
# Runs rm65-sim on an ephemeral loopback port, then expect.cmake on an app with "@PORT@" in its
# arguments replaced by that port; stops the simulator afterwards.
#   loopback.sh CMAKE SIM SIM_ARGS("a|b") EXPECT_CMAKE -DAPP=... -DARGS=...@PORT@... [-D...]
set -euo pipefail
cmake_exe=$1 sim=$2 sim_args=$3 expect=$4
shift 4
out=$(mktemp)
IFS='|' read -r -a sargs <<<"$sim_args"
"$sim" --listen 127.0.0.1:0 "${sargs[@]}" >"$out" 2>&1 &
pid=$!
trap 'kill "$pid" 2>/dev/null || true; wait "$pid" 2>/dev/null || true; rm -f "$out"' EXIT
port=""
for _ in $(seq 1 200); do
  port=$(sed -n 's/^rm65-sim listening on 127\.0\.0\.1:\([0-9]*\).*/\1/p' "$out")
  [ -n "$port" ] && break
  kill -0 "$pid" 2>/dev/null || { cat "$out" >&2; exit 1; }
  sleep 0.05
done
[ -n "$port" ] || { echo "loopback.sh: rm65-sim did not start" >&2; exit 1; }
defs=()
for a in "$@"; do defs+=("${a//@PORT@/$port}"); done
"$cmake_exe" "${defs[@]}" -P "$expect"
