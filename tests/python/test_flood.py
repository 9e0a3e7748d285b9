"""Flood (the hardening issue, part 4): 20 000 datagrams a second from system 42 at the daemon's
own `udpin` port (behind a router) — a valid frame of every kind it reads, some addressed to it, and garbage
(`attacker.py every-kind`) — while it holds 7.5 m on the bundled SITL at x5, against a quiet
window of the same length just before it:

- the truth's hold RMS under the flood within 10 % of the quiet window's (+ 0.02 cm, the
  spread of two quiet windows of this length), DH_DEPTH unchanged, still ENGAGED;
- the daemon's reader never falls behind: the ATTITUDE-in → commands-handed latency it logs
  per tick (the `-latency.csv`) has a p99 under 20 ms, and the ticks keep their 50 Hz of vehicle
  time;
- its CPU (a share of one core) and its resident memory, quiet and flooded, are printed.

`DEPTHHOLD_FLOOD_S` sets the flood's wall seconds (default 20 in CI; the issue's is 60)."""

import csv
import os
import subprocess
import sys
import time
from pathlib import Path

from conftest import spawn
from test_security import FLOOD_HZ, SPEEDUP, finish, held, rms

FLOOD_S = float(os.environ.get("DEPTHHOLD_FLOOD_S", "20"))
LATENCY_P99_MAX_S = 0.020


def cpu_s(pid):
    """User plus system CPU seconds of a process so far."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def rss_kb(pid):
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1])
    raise AssertionError("no VmRSS")


def latencies(log_dir, t0, t1):
    """Handed latencies (s) of the ticks between vehicle times t0 and t1."""
    path = next(p for p in log_dir.glob("depthhold-*-latency.csv"))
    with open(path) as f:
        rows = [r for r in csv.DictReader(f) if t0 <= float(r["t"]) < t1]
    return sorted(int(r["handed_ns"]) / 1e9 for r in rows)


def p99(values):
    return values[min(len(values) - 1, int(0.99 * len(values)))]


def test_every_kind_flood_at_20000_a_second_leaves_the_hold_and_the_reader_alone(rigs):
    # The daemon listening (udpin, behind a router as on BlueOS): the flood reaches its socket
    # (a udpout socket is connected to its one peer, and the kernel drops the rest).
    rig = held(rigs, router=True)
    g = rig.gcs
    pid = rig.daemon.pid
    window = FLOOD_S * SPEEDUP

    t_q0, cpu_q0, wall_q0 = g.t, cpu_s(pid), time.monotonic()
    g.run_until(t_q0 + window)
    t_q1, cpu_q1, wall_q1 = g.t, cpu_s(pid), time.monotonic()
    quiet = rms(g, t_q0, t_q1)
    rss_quiet = rss_kb(pid)

    attacker = spawn([sys.executable, Path(__file__).parent / "attacker.py", rig.daemon_port,
                      "every-kind", FLOOD_HZ, FLOOD_S], rig.dir / "every-kind.stderr",
                     stdout=subprocess.PIPE)
    t_f0, cpu_f0, wall_f0 = g.t, cpu_s(pid), time.monotonic()
    [sent] = finish(rig, [attacker], FLOOD_S)
    t_f1, cpu_f1, wall_f1 = g.t, cpu_s(pid), time.monotonic()
    rss_flood = rss_kb(pid)
    flood = rms(g, t_f0, t_f1)
    g.run_until(t_f1 + 2)
    assert rig.daemon.poll() is None, f"the daemon exited:\n{rig.daemon_log()}"
    assert g.read_param("DH_DEPTH") == 7.5, "DH_DEPTH changed"
    assert g.read_param("DH_STATE") == 1, "no longer ENGAGED"

    lat_quiet = latencies(rig.log_dir, t_q0, t_q1)
    lat_flood = latencies(rig.log_dir, t_f0, t_f1)
    ticks_per_s = len(lat_flood) / (t_f1 - t_f0)
    print(f"\nflood every kind: {sent} datagrams in {wall_f1 - wall_f0:.1f} s wall "
          f"({sent / (wall_f1 - wall_f0):.0f}/s, {t_f1 - t_f0:.0f} s vehicle); hold RMS "
          f"{100 * flood:.3f} cm flooded vs {100 * quiet:.3f} cm quiet (x{flood / quiet:.2f}); "
          f"handed latency p50/p99 {1e3 * lat_flood[len(lat_flood) // 2]:.2f}/"
          f"{1e3 * p99(lat_flood):.2f} ms flooded vs {1e3 * lat_quiet[len(lat_quiet) // 2]:.2f}/"
          f"{1e3 * p99(lat_quiet):.2f} ms quiet; {ticks_per_s:.1f} ticks per vehicle s; "
          f"daemon CPU {100 * (cpu_f1 - cpu_f0) / (wall_f1 - wall_f0):.1f} % flooded vs "
          f"{100 * (cpu_q1 - cpu_q0) / (wall_q1 - wall_q0):.1f} % quiet of one core; "
          f"RSS {rss_quiet} -> {rss_flood} kB")
    assert sent > 0.9 * FLOOD_HZ * FLOOD_S, f"the attacker sent only {sent}"
    assert flood <= 1.10 * quiet + 0.0002, (
        f"hold RMS {100 * flood:.3f} cm under the flood against {100 * quiet:.3f} cm quiet")
    assert p99(lat_flood) < LATENCY_P99_MAX_S, (
        f"the reader fell behind: p99 {1e3 * p99(lat_flood):.1f} ms")
    assert ticks_per_s > 45, f"{ticks_per_s:.1f} ticks per vehicle second under the flood"
