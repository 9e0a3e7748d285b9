#!/usr/bin/env bash
# The offline simulator beside Fossen's PythonVehicleSimulator, on the same 600 s dive to
# 10 m of a REMUS 100, in one invocation: `benches/peer-remus100.sh [RUNS]`.
#
# Ours: `depthhold-sitl sim` on the realistic 0 -> 10 m dive (sitl/scenarios/realistic-dive.toml)
# flown for 600 s — the daemon's Pilot at 50 Hz, the 6-DOF plant (RK4, one step per 20 ms tick), every
# sensor, the record of every tick; the time is the run's own `wall_s` (no CSV, no plot).
# The peer: `remus100('depthHeadingAutopilot', 10, 0, 1525, 0.0, 0)` with
# `simulate(N=30000, h=0.02)` (its PID depth-heading autopilot, Euler at 50 Hz, numpy), timed
# around `simulate`. The peer lives in DEPTHHOLD_PEERS (default ../shared/peers) and runs in
# a venv of its own (target/venv-peer, numpy and matplotlib, which its `lib` imports).
# Prints each time, the best of RUNS (default 3) and the ratio.
set -euo pipefail
cd "$(dirname "$0")/.."
runs=${1:-3}
peers=${DEPTHHOLD_PEERS:-../shared/peers}
peer_src="$peers/PythonVehicleSimulator/src"
if [[ ! -d $peer_src/python_vehicle_simulator ]]; then
    echo "peer-remus100: no PythonVehicleSimulator under $peers (set DEPTHHOLD_PEERS)" >&2
    exit 2
fi

cargo build --release -q -j2 -p depthhold-sitl
venv=target/venv-peer
if [[ ! -x $venv/bin/python ]]; then
    python3 -m venv "$venv"
    "$venv/bin/pip" install -q numpy matplotlib
fi

work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
# The dive scenario for 600 s (its parameter file by absolute path: the copy lives elsewhere).
sed -e "s|^duration_s = .*|duration_s = 600.0|" \
    -e "s|\"../../params/|\"$PWD/params/|" \
    sitl/scenarios/realistic-dive.toml > "$work/dive600.toml"

ours=()
for _ in $(seq "$runs"); do
    line=$(target/release/depthhold-sitl sim "$work/dive600.toml" --no-plot --json \
        --out "$work/out" | tail -1)
    ours+=("$(python3 -c 'import json,sys; print(json.loads(sys.argv[1])["wall_s"])' "$line")")
done

peer=()
for _ in $(seq "$runs"); do
    peer+=("$(PYTHONPATH="$peer_src" MPLBACKEND=Agg "$venv/bin/python" - <<'EOF'
import time
from python_vehicle_simulator.vehicles import remus100
from python_vehicle_simulator.lib import simulate

vehicle = remus100("depthHeadingAutopilot", 10, 0, 1525, 0.0, 0)
start = time.perf_counter()
simulate(30000, 0.02, vehicle)
print(time.perf_counter() - start)
EOF
)")
done

python3 - "${ours[*]}" "${peer[*]}" <<'EOF'
import sys
ours = [float(x) for x in sys.argv[1].split()]
peer = [float(x) for x in sys.argv[2].split()]
o, p = min(ours), min(peer)
print("600 s dive of a REMUS 100, wall seconds per run (best of %d):" % len(ours))
print("  depthhold-sitl sim       %s  best %.4f s  (%.0fx real time)"
      % (" ".join("%.4f" % x for x in ours), o, 600 / o))
print("  PythonVehicleSimulator   %s  best %.2f s  (%.0fx real time)"
      % (" ".join("%.2f" % x for x in peer), p, 600 / p))
print("  ratio: depthhold-sitl is %.0fx faster" % (p / o))
EOF
