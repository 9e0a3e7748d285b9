#!/usr/bin/env bash
# The offline simulator's cost on the 600 s dive as an instruction count, which — unlike a
# time — a shared, noisy machine repeats exactly: `benches/sim-instructions.sh [OTHER_BINARY]`.
#
# Counts (valgrind's callgrind, Debian's `valgrind` package) the instructions of
# `depthhold_sitl::sim::run_with` — the closed loop and the run's metrics, what `wall_s` times,
# without reading the scenario or writing the CSV — for the realistic 0 -> 10 m dive flown for
# 600 s. With OTHER_BINARY (another build's `depthhold-sitl`) counts that one too and prints
# the ratio. Instructions are not seconds (a division or a cache miss costs more than an
# add), so quote a time beside it; but a change that removes work shows here at once.
set -euo pipefail
cd "$(dirname "$0")/.."
if ! command -v valgrind >/dev/null; then
    echo "sim-instructions: valgrind is not installed (apt-get install valgrind)" >&2
    exit 2
fi
cargo build --release -q -j2 -p depthhold-sitl
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
sed -e "s|^duration_s = .*|duration_s = 600.0|" \
    -e "s|\"../../params/|\"$PWD/params/|" \
    sitl/scenarios/realistic-dive.toml > "$work/dive600.toml"

count() {
    valgrind --tool=callgrind --callgrind-out-file="$work/cg.out" \
        --toggle-collect='depthhold_sitl::sim::run_with*' \
        "$1" sim "$work/dive600.toml" --no-plot --json --out "$work/out" \
        >/dev/null 2>"$work/cg.log"
    sed -n 's/.*Collected : \([0-9]*\).*/\1/p' "$work/cg.log"
}

ours=$(count target/release/depthhold-sitl)
echo "600 s dive, instructions in sim::run_with: $ours (this build)"
if [[ $# -ge 1 ]]; then
    other=$(count "$1")
    echo "600 s dive, instructions in sim::run_with: $other ($1)"
    python3 -c 'import sys; print("ratio other / this build: %.2f" % (int(sys.argv[1]) / int(sys.argv[2])))' \
        "$other" "$ours"
fi
