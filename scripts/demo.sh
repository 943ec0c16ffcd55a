#!/usr/bin/env bash
# The README's main command: install what is needed, build the release apps, and run the main
# job on its embedded defaults — rm65-sim (the RM-65 controller simulator) on loopback, and
# scrubplan-run against it: the default scene (the MakeHuman back seen by the virtual D435-like
# depth camera from 0.7 m, with depth noise) planned segment by segment on one thread while the
# other streams the joint setpoints at 10 ms; the report (time to first command, planning,
# motion, real-time counters, tracking error against the simulator's log, the paper's Table 1
# both ways); then the simulator is stopped. About 45 s of motion (4 scan lines).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/install-deps.sh
cmake --preset release >/dev/null
cmake --build --preset release --target scrubplan-run rm65-sim >/dev/null
out=build/release/demo
mkdir -p "$out"
apps=build/release/apps
echo "demo: rm65-sim on loopback (its executed-motion log: $out/sim_exec.csv)"
bash scripts/with-sim.sh "$apps/rm65-sim" "--log|$out/sim_exec.csv" \
  "$apps/scrubplan-run" --robot "127.0.0.1:@PORT@" --lines 4 --sim-log "$out/sim_exec.csv"
