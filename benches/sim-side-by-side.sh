#!/usr/bin/env bash
# The offline simulator's 600 s dive timed side by side with another revision's build, in
# alternating runs so that both see the same machine: `benches/sim-side-by-side.sh [REV] [PAIRS]`.
#
# REV defaults to 88c21503, the build whose README measured "84 ms quiet" for 600 s of flight
# (the figure the speed goal of ≥ 20 000× real time, ≤ 30 ms, was set against). It is built
# once into target/side-by-side/REV (a git worktree of the same repository; a few minutes).
# Both fly the realistic 0 -> 10 m dive for 600 s (sitl/scenarios/realistic-dive.toml) with
# `sim --json --no-plot`; the time is each run's own `wall_s` (the closed loop and its record,
# not the CSV). Prints the minimum and median of each over PAIRS (default 21) pairs, the
# median of the per-pair ratios, and this build's real-time factor. On a shared machine the
# times move with the neighbours; the per-pair ratio is what carries over to a quiet day.
set -euo pipefail
cd "$(dirname "$0")/.."
rev=${1:-88c21503}
pairs=${2:-21}
other_dir=target/side-by-side/$rev
if [[ ! -d $other_dir ]]; then
    mkdir -p target/side-by-side
    git worktree add -f --detach "$other_dir" "$rev" >/dev/null
fi
if [[ ! -x $other_dir/target/release/depthhold-sitl ]]; then
    (cd "$other_dir" && cargo build --release -q -j2 -p depthhold-sitl)
fi
cargo build --release -q -j2 -p depthhold-sitl
ours=target/release/depthhold-sitl
other=$other_dir/target/release/depthhold-sitl

work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
dive() {
    sed -e "s|^duration_s = .*|duration_s = 600.0|" \
        -e "s|\"../../params/|\"$1/params/|" \
        "$1/sitl/scenarios/realistic-dive.toml" > "$2"
}
dive "$PWD" "$work/ours.toml"
dive "$PWD/$other_dir" "$work/other.toml"
wall() {
    "$1" sim "$2" --no-plot --json --out "$work/out" 2>/dev/null |
        sed -n 's/.*"wall_s":\([0-9.e-]*\).*/\1/p'
}
for _ in $(seq "$pairs"); do
    echo "$(wall "$other" "$work/other.toml") $(wall "$ours" "$work/ours.toml")"
done > "$work/pairs"

median() { sort -g | awk '{v[NR] = $1} END {print (NR % 2) ? v[(NR + 1) / 2] : (v[NR / 2] + v[NR / 2 + 1]) / 2}'; }
other_min=$(cut -d' ' -f1 "$work/pairs" | sort -g | head -1)
ours_min=$(cut -d' ' -f2 "$work/pairs" | sort -g | head -1)
other_med=$(cut -d' ' -f1 "$work/pairs" | median)
ours_med=$(cut -d' ' -f2 "$work/pairs" | median)
ratio=$(awk '{print $1 / $2}' "$work/pairs" | median)
awk -v rev="$rev" -v n="$pairs" -v om="$other_min" -v od="$other_med" -v um="$ours_min" \
    -v ud="$ours_med" -v r="$ratio" 'BEGIN {
    printf "600 s dive, %d alternating pairs (wall_s of each run)\n", n
    printf "  %-12s min %6.1f ms, median %6.1f ms\n", rev, om * 1e3, od * 1e3
    printf "  %-12s min %6.1f ms, median %6.1f ms: %.0fx real time at the minimum, %.0fx at the median\n", "this build", um * 1e3, ud * 1e3, 600 / um, 600 / ud
    printf "  this build is %.2fx faster (median of the pairs'"'"' ratios; %.2fx by the minima)\n", r, om / um
}'
