"""Depth hold as a user checks it with pymavlink: the daemon, told by PARAM_SET through the
vehicle, dives the SITL to 10 m and holds it; follows 10 + 2 sin(0.1 t); takes a new set-point
from SET_POSITION_TARGET_GLOBAL_INT; and rides out a buoyancy change. The truth is the SITL's
GLOBAL_POSITION_INT (its true depth); every duration is vehicle time."""

import math
import time

import pytest

from helpers import DAEMON, LIMIT_S, M, rms


def test_dives_to_ten_metres_and_holds_it(rigs):
    rig = rigs()
    g = rig.gcs
    assert g.set_param("DH_DEPTH", 10) == 10
    # The daemon takes its depth zero from the vehicle, which zeroed its water sensor where
    # the hull floats, as ArduSub does at boot: depth is measured from there by both.
    t_cal, _, _ = g.text("surface pressure calibrated")
    g.text("by the autopilot (BARO2_GND_PRESS)", since=t_cal)  # its continuation line
    g.run_until(t_cal + 0.5)
    afloat = g.truth[-1][1]
    assert abs(afloat) < 0.02, f"afloat at {afloat} m below the zero"
    t0 = rig.engage()
    g.run_until(t0 + 120)

    held = g.depths(t0 + 60, t0 + 120)
    assert len(held) > 1000, f"{len(held)} GLOBAL_POSITION_INT in 60 s"
    worst = max(abs(d - 10) for _, d in held)
    print(f"\nhold: |depth - 10 m| from 60 s to 120 s after engaging <= {100 * worst:.2f} cm "
          f"over {len(held)} samples")
    assert worst < 0.10
    assert min(d for _, d in g.depths(t0, t0 + 5)) < 1.0, "it started at the surface"

    # The daemon's own error report agrees with the truth: DH_ZERR = z_est - z_d.
    zerr = [(t, v) for t, v in g.named.get("DH_ZERR", []) if t0 + 60 <= t <= t0 + 120]
    zd = dict(g.named.get("DH_ZD", []))
    assert len(zerr) > 30, f"{len(zerr)} DH_ZERR reports"
    gaps = []
    for t, v in zerr:
        truth = g.depth_at(t) - zd.get(t, 10.0)
        if not math.isnan(truth):
            gaps.append(abs(v - truth))
    assert len(gaps) > 30
    print(f"DH_ZERR against the truth: {len(gaps)} reports, largest gap {100 * max(gaps):.2f} cm")
    assert max(gaps) < 0.05


def sine(t, t_start):
    return 10.0 + 2.0 * math.sin(0.1 * (t - t_start))


def test_tracks_the_sine_and_follows_a_new_set_point(rigs):
    rig = rigs(depth=10.0)
    g = rig.gcs
    t0 = rig.engage()
    g.run_until(t0 + 20)
    assert g.set_param("DH_TRAJ_AMP", 2) == 2
    assert g.set_param("DH_TRAJ_OMG", 0.1) == pytest.approx(0.1)  # float32 on the wire
    t_sine = g.t
    assert g.set_param("DH_TRAJ", 1) == 1
    # 20 s to converge onto the sine, then a full period (63 s) scored.
    g.run_until(t_sine + 20 + 63)
    errors = [d - sine(t, t_sine) for t, d in g.depths(t_sine + 20, t_sine + 83)]
    assert len(errors) > 1000
    score = rms(errors)
    print(f"\nsine 10 + 2 sin(0.1 t): RMS {100 * score:.2f} cm over one period after 20 s, "
          f"largest {100 * max(map(abs, errors)):.2f} cm")
    assert score < 0.05

    # Back to a hold, then a new depth from a ground station's set-point message.
    assert g.set_param("DH_TRAJ", 0) == 0
    g.run_until(g.t + 20)
    since = g.t
    ignore_all_but_z = 0b110111111011  # ignore x, y, velocities, accelerations, yaw, yaw rate
    g.conn.mav.set_position_target_global_int_send(
        int(g.t * 1000), 1, DAEMON, M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, ignore_all_but_z,
        0, 0, -14.0, 0, 0, 0, 0, 0, 0, 0, 0,
    )
    echo = g.param_echo("DH_DEPTH")
    assert echo.param_value == 14.0, "the set-point became DH_DEPTH"
    g.text("set-point 14.00 m", since=since)
    g.run_until(since + 50)
    late = g.depths(since + 35, since + 50)
    worst = max(abs(d - 14) for _, d in late)
    print(f"set-point 10 -> 14 m by SET_POSITION_TARGET_GLOBAL_INT: |depth - 14 m| from 35 s "
          f"to 50 s after it <= {100 * worst:.2f} cm")
    assert worst < 0.10


def recovery(g, t_step, t_end, band):
    """Peak |error| after `t_step`, and how long after it |error| entered `band` for good."""
    errors = [(t, d - 10.0) for t, d in g.depths(t_step, t_end)]
    peak = max(abs(e) for _, e in errors)
    outside = [t for t, e in errors if abs(e) >= band]
    back = (outside[-1] - t_step) if outside else 0.0
    return peak, back


def test_buoyancy_change_is_rejected_by_the_adaptive_law(rigs):
    """+5 N of buoyancy mid-run on the adaptive law and, side by side in a second SITL and
    daemon, on the PID (DH_LAW = 2). The adaptive law must be back within 2 cm in 60 s; the
    PID's figure is printed beside it."""
    adaptive = rigs(depth=10.0)
    pid = rigs(depth=10.0, params={"DH_LAW": 2})
    pair = {"backstepping": adaptive.gcs, "pid": pid.gcs}
    starts = {name: rig.engage() for name, rig in (("backstepping", adaptive), ("pid", pid))}

    def run_both(offset):
        """Pump both ground stations until each vehicle reaches its own start + offset."""
        end = time.monotonic() + offset / adaptive.speedup * 3 + LIMIT_S
        while any(g.t < starts[name] + offset for name, g in pair.items()):
            assert time.monotonic() < end, f"the vehicles did not reach {offset} s"
            for name, g in pair.items():
                if g.t < starts[name] + offset:
                    g.pump(0.002)

    run_both(40)
    steps = {}
    for name, g in pair.items():
        steps[name] = g.t
        assert g.set_param("SIM_BUOYANCY", 5.0, component=1) == 5.0
    run_both(40 + 80)
    figures = {}
    for name, g in pair.items():
        peak, back = recovery(g, steps[name], steps[name] + 80, 0.02)
        late = [abs(d - 10) for _, d in g.depths(steps[name] + 60, steps[name] + 80)]
        figures[name] = (peak, back, max(late))
        print(f"\n{name}: +5 N buoyancy -> peak error {100 * peak:.1f} cm, within 2 cm "
              f"for good {back:.1f} s later; |error| 60-80 s after <= {100 * max(late):.2f} cm",
              end="")
    print()
    peak, back, late = figures["backstepping"]
    assert back <= 60.0, f"the adaptive law took {back:.1f} s to come back within 2 cm"
    assert late < 0.02
    assert all(math.isfinite(v) for v in figures["pid"])
