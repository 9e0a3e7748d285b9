"""The daemon beside a real ArduSub SITL (ArduPilot's own firmware, `ardusub.py`): reached
through ArduSub's routing, holding 5 m and 10 m and the sine as well as on the bundled SITL,
one depth for the daemon and for ArduSub, a buoyancy step, IDLE on disarm, the telemetry-stall
failsafe, the default ±0.2 m barometer noise, and the watchdog script that puts the fins at
trim when the daemon is killed. Skipped, with the reason, without an ArduSub SITL
(`DEPTHHOLD_ARDUSUB`). Every duration is vehicle time; figures are printed."""

import math
import statistics
import time

import pytest

from ardusub import request_servo_outputs
from conftest import param_table
from helpers import DAEMON, M, rms

TRIM = 1500


def std(values):
    return statistics.pstdev(values) if len(values) > 1 else math.nan


def story_gap(rig, t0, t1):
    """The daemon's DH_ZERR against ArduSub's own depth minus the daemon's DH_ZD, at each
    report in [t0, t1]: (RMS of the gaps, mean gap, reports)."""
    g = rig.gcs
    zd = dict(g.named.get("DH_ZD", []))
    gaps = []
    for t, zerr in g.named.get("DH_ZERR", []):
        if t0 <= t <= t1 and t in zd:
            ardusub = g.depth_at(t)
            if not math.isnan(ardusub):
                gaps.append(zerr - (ardusub - zd[t]))
    assert len(gaps) > 10, f"{len(gaps)} DH_ZERR reports in [{t0}, {t1}]"
    return rms(gaps), statistics.fmean(gaps), len(gaps)


def test_ardusub_routes_the_daemons_heartbeat_and_parameters(ardusub_rigs):
    rig = ardusub_rigs()
    g = rig.gcs
    assert g.daemon_heartbeats > 0, "the daemon's HEARTBEAT came through ArduSub"
    # The whole list, from component 192 only.
    table = param_table()
    g.drain()
    g.conn.mav.param_request_list_send(1, DAEMON)
    seen = {}
    g.wait("the daemon's parameter list",
           lambda: len({m.param_index for m in g.daemon_params}) >= len(table), limit_s=30)
    for m in g.daemon_params:
        seen[m.param_index] = (m.param_id, m.param_count)
    assert sorted(seen) == [i for i, _, _ in table]
    assert {c for _, c in seen.values()} == {len(table)}
    assert all(seen[i][0] == name for i, name, _ in table)
    # A set, echoed and in force; a refusal, with the old value and the reason.
    assert g.set_param("DH_K1", 0.45) == pytest.approx(0.45)
    assert g.read_param("DH_K1") == pytest.approx(0.45)
    since = g.t
    assert g.set_param("DH_K1", 1e6) == pytest.approx(0.45)
    _, _, why = g.text("DH_K1", since=since)
    print(f"\n{len(seen)} parameters listed through ArduSub; refusal: {why!r}")


@pytest.mark.parametrize("mode", [0, 2], ids=["do_set_servo", "script"])
def test_ardusub_holds_5_then_10_metres_and_agrees_with_ardusub(ardusub_rigs, mode):
    """Armed as soon as ArduSub allows it (the daemon has its zero from ArduSub at once), dive
    to 5 m and hold, then to 10 m and hold. The watchdog script runs in both; DH_OUT_MODE 2
    sends it the fin commands."""
    rig = ardusub_rigs(params={"DH_OUT_MODE": mode}, scripts=True)
    g = rig.gcs
    wall0, v0 = time.monotonic(), g.t
    t0 = rig.engage()
    figures = []
    for depth, start in ((5.0, t0), (10.0, None)):
        if start is None:
            start = g.t
            assert g.set_param("DH_DEPTH", depth) == depth
        g.run_until(start + 90)
        zero = rig.zero(start + 60, start + 90)
        truth = rig.hold_errors(start + 60, start + 90, zero)
        ardusub = [d - depth for t, d in g.truth if start + 60 <= t <= start + 90]
        gap, mean_gap, n = story_gap(rig, start + 60, start + 90)
        ticks = [r for r in rig.ticks(until=start + 90) if start + 60 <= float(r["t"]) <= start + 90]
        stern = std([float(r["stern_deg"]) for r in ticks])
        figures.append((depth, rms(truth), rms(ardusub), gap, stern))
        print(f"\nDH_OUT_MODE {mode}, hold {depth:.0f} m, 60-90 s: truth RMS "
              f"{100 * rms(truth):.2f} cm (max {100 * max(map(abs, truth)):.2f}), ArduSub's "
              f"depth RMS {100 * rms(ardusub):.2f} cm; DH_ZERR vs ArduSub's depth: RMS gap "
              f"{100 * gap:.2f} cm, mean {100 * mean_gap:+.2f} cm ({n} reports); stern std "
              f"{stern:.2f} deg; ArduSub's zero {100 * zero:.1f} cm below the surface",
              end="")
        assert len(truth) > 1000
        assert rms(truth) <= 0.01
        assert rms(ardusub) <= 0.01
        assert gap <= 0.01
    print(f"\n{g.t - v0:.0f} s of vehicle time in {time.monotonic() - wall0:.0f} s of wall time")


def test_ardusub_disarm_goes_idle_with_the_fins_at_trim(ardusub_rigs):
    rig = ardusub_rigs()
    g = rig.gcs
    servos = request_servo_outputs(g)
    t0 = rig.engage()
    g.run_until(t0 + 30)
    assert any(r[1] != TRIM for r in servos if r[0] > t0 + 10), "the stern plane works"
    t_off = g.t
    g.arm(False)
    g.text("IDLE: disarmed", since=t_off)
    g.run_until(t_off + 5)
    # The daemon learns of the disarm from ArduSub's 1 Hz HEARTBEAT.
    went = next(r[0] for r in servos if r[0] > t_off and r[1:] == (TRIM, TRIM, TRIM))
    assert went - t_off <= 1.2, f"trim {went - t_off:.2f} s after the disarm"
    after = [r for r in servos if r[0] >= went]
    assert all(r[1:] == (TRIM, TRIM, TRIM) for r in after), after[-3:]
    assert g.read_param("DH_STATE") == 0
    print(f"\ndisarmed: IDLE; SERVO_OUTPUT_RAW 9/10/11 at {after[-1][1:]} "
          f"{went - t_off:.2f} s after the disarm command and for the {after[-1][0] - went:.1f} s "
          f"after")
