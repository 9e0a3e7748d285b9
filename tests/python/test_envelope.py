"""The flight envelope as a user meets it over MAVLink: a vehicle flown slower than the
1.54 m/s the preset was tuned at, and the speed changed in mid-hold from QGroundControl's
parameter editor (DH_U0 alone, nothing else). The truth is the SITL's GLOBAL_POSITION_INT
(its true depth and ground velocity); every duration is vehicle time."""

import math

from ardusub import tick_log
from helpers import longest_against_the_plane, rms


def speed_recorder(g):
    """Record the true ground speed (GLOBAL_POSITION_INT vx, vy) as (t, m/s)."""
    speeds = []

    def hook(m):
        if m.get_type() == "GLOBAL_POSITION_INT" and m.get_srcComponent() == 1:
            speeds.append((m.time_boot_ms / 1000.0, math.hypot(m.vx, m.vy) / 100.0))

    g.hooks.append(hook)
    return speeds


def mean_between(samples, t0, t1):
    values = [v for t, v in samples if t0 <= t <= t1]
    assert values, f"no samples from {t0:.1f} to {t1:.1f} s"
    return sum(values) / len(values)


def test_a_slow_vehicle_holds_with_only_its_speed_changed(rigs):
    rig = rigs(depth=10.0, params={"DH_U0": 0.9})
    g = rig.gcs
    speeds = speed_recorder(g)
    t0 = rig.engage()
    g.run_until(t0 + 150)
    held = [d for _, d in g.depths(t0 + 60, t0 + 150)]
    speed = mean_between(speeds, t0 + 60, t0 + 150)
    print(f"\n0.9 m/s: RMS {100 * rms([d - 10 for d in held]):.2f} cm, worst "
          f"{100 * max(abs(d - 10) for d in held):.2f} cm at {speed:.3f} m/s")
    assert abs(speed - 0.9) < 0.03, f"flying at {speed:.3f} m/s"
    assert rms([d - 10 for d in held]) < 0.03
    # A latched failsafe is the hold's; a telemetry one can be the loaded machine's.
    assert not [x for x in g.texts if x[0] >= t0 and "FAILSAFE latched" in x[2]], g.texts


def test_the_speed_changed_in_mid_hold_keeps_the_depth(rigs):
    rig = rigs(depth=10.0)
    g = rig.gcs
    speeds = speed_recorder(g)
    t0 = rig.engage()
    g.run_until(t0 + 40)
    assert g.set_param("DH_U0", 1.0) == 1.0
    t1 = g.t
    g.run_until(t1 + 100)
    assert g.set_param("DH_U0", 2.0) == 2.0
    t2 = g.t
    g.run_until(t2 + 100)
    worst = max(abs(d - 10) for _, d in g.depths(t0 + 20, g.t))
    slow = mean_between(speeds, t1 + 60, t1 + 100)
    fast = mean_between(speeds, t2 + 60, t2 + 100)
    print(f"\n1.54 -> 1.0 -> 2.0 m/s: worst |depth - 10 m| {100 * worst:.2f} cm from 20 s after "
          f"engaging; speeds {slow:.3f}, {fast:.3f} m/s")
    assert abs(slow - 1.0) < 0.03 and abs(fast - 2.0) < 0.05, (slow, fast)
    assert worst < 0.03
    # A latched failsafe is the hold's; a telemetry one can be the loaded machine's.
    assert not [x for x in g.texts if x[0] >= t0 and "FAILSAFE latched" in x[2]], g.texts


def test_a_vehicle_too_heavy_for_its_speed_is_told_and_dh_spd_auto_speeds_it_up(rigs):
    """6 N heavy at 1.0 m/s: the stern plane's travel does not carry it there. The daemon says
    so in numbers; with DH_SPD_AUTO 1 it raises the speed (within DH_U_MAX) and holds. The fin
    check (DH_FS_FIN_S, 2 s as shipped) is on: the plane at its limit, the nose turns against
    it for seconds, as behind a jammed plane, but the law's pitch model finds the plane's
    moment there (a few % missing; a jam misses all of it), so it does not latch — latched, it
    would stop the propeller and the heavy vehicle would sink."""
    rig = rigs(depth=10.0, params={"DH_U0": 1.0, "DH_SPD_AUTO": 1})
    g = rig.gcs
    speeds = speed_recorder(g)
    assert g.set_param("SIM_BUOYANCY", -6.0, component=1) == -6.0
    t0 = rig.engage()
    t_told, _, told = g.text("the stern plane trims at", since=t0, limit_s=120)
    g.run_until(t_told + 150)
    said = " ".join(x[2] for x in g.texts if x[0] >= t_told - 1)
    held = [d - 10 for _, d in g.depths(g.t - 60, g.t)]
    speed = mean_between(speeds, g.t - 60, g.t)
    longest = longest_against_the_plane(tick_log(rig.log_dir, g, until=t_told), t0, 15.0)
    print(f"\n{told!r} at {t_told - t0:.0f} s; the plane at its limit with the pitch against "
          f"it for {longest:.1f} s; last 60 s: RMS {100 * rms(held):.2f} cm at {speed:.3f} m/s")
    assert longest >= 2.0, f"premise: {longest} s against the plane (DH_FS_FIN_S 2 s)"
    assert "at 1.00 m/s" in told and "raise DH_U0 to" in said and "DH_SPD_AUTO" in said, said
    assert 1.15 < speed <= 2.0, speed
    assert rms(held) < 0.03
    assert not [x for x in g.texts if x[0] >= t0 and "FAILSAFE latched" in x[2]], g.texts
