#!/usr/bin/env bash
# Runs a command against rm65-sim on an ephemeral loopback port, then stops the simulator.
#   with-sim.sh SIM SIM_ARGS COMMAND [ARGS...]
# SIM_ARGS are the simulator's own options joined by '|' ("" for none); every "@PORT@" in the
# command's arguments becomes the simulator's port. Exits with the command's exit code. Used by
# scripts/demo.sh (the README's main command) and the scrubplan-run app tests.
set -euo pipefail
sim=$1 sim_args=$2
shift 2
out=$(mktemp)
sargs=()
[ -n "$sim_args" ] && IFS='|' read -r -a sargs <<<"$sim_args"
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
[ -n "$port" ] || { echo "with-sim.sh: rm65-sim did not start" >&2; exit 1; }
cmd=()
for a in "$@"; do cmd+=("${a//@PORT@/$port}"); done
"${cmd[@]}"
