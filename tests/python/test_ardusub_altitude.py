"""Altitude hold (bottom following, DH_MODE 1) beside a real ArduSub SITL (`ardusub.py`).

The physics (`depthhold-sitl json-physics --scenario`, the altitude-step scenario: REMUS 100
at 1.5 m/s north over a flat 20 m seafloor with a 2 m step up at 150 m along track) knows the
seafloor and hands ArduSub the downward range as `rng_1` in every JSON reply; ArduSub's SITL
rangefinder driver (RNGFND1_TYPE 100) makes it its rangefinder 1 and streams it as
DISTANCE_SENSOR; the daemon asks for that at 10 Hz and chases seafloor - DH_ALT. So the range
the daemon flies on has been through ArduPilot's rangefinder library and its MAVLink.

The scenario starts the vehicle 15 m deep. That is fine for looking at the range, but not for
flying: ArduSub takes its depth zero where it boots, and whenever its barometer then reads a
"positive altitude" (shallower than that zero) it re-calibrates the zero to the present
pressure, armed or not (`Sub::read_barometer`). Booted at 15 m, it re-zeroes all the way up the
step: its EKF's height and vertical velocity freeze, and the daemon, which fuses ArduSub's
LOCAL_POSITION_NED velocity, loses its depth (seen: 8 m off within 10 s, the vehicle climbing
to 6.7 m). A real vehicle boots at the surface; so the hold is flown from the surface: the
same scenario with the vehicle starting at depth 0, engaged there in DH_MODE 1, the daemon
dives to 5 m over the 20 m bottom (15 m deep) and follows it over the step.

Skipped, with the reason, without an ArduSub SITL (`DEPTHHOLD_ARDUSUB`). Every duration is
vehicle time; figures are printed.
"""

import bisect
import math
import tomllib

import pytest

import ardusub
from ardusub import ArduSubRig, launcher
from conftest import REPO
from helpers import DAEMON, VEHICLE, M, rms

SCENARIO = REPO / "sitl" / "scenarios" / "altitude-step.toml"

# ArduSub's side. Its sub.parm has RNGFND1_TYPE 1 (analog, fed by SITL's own height above
# ground, which knows nothing of the physics' seafloor); type 100 ("SITL") reads the JSON
# backend's rng_1. A rangefinder type is taken at boot only, so it is a launch default here.
# ORIENT 25 (PITCH_270, downward) is ArduPilot's default and is set to say so; MIN/MAX are the
# scenario's rangefinder's limits (0.3-30 m).
ARDUSUB_RANGEFINDER = {
    "RNGFND1_TYPE": 100,
    "RNGFND1_ORIENT": 25,
    "RNGFND1_MIN": 0.3,
    "RNGFND1_MAX": 30.0,
}
# The daemon: altitude hold, 5 m (its own parameters; the scenario's [set] is the offline
# simulator's).
ALTITUDE_PARAMS = {"DH_MODE": 1, "DH_ALT": 5}


def surface_start(directory):
    """The altitude-step scenario with the vehicle starting at the surface (see the module's
    docstring), written into `directory`."""
    text = SCENARIO.read_text()
    start = "initial = { depth_m = 15.0,"
    params = 'params = ["../../params/remus100.parm"]'
    assert start in text and params in text, "the altitude-step scenario changed: update this"
    remus = (SCENARIO.parent / "../../params/remus100.parm").resolve()
    # At rest, as ArduSub's own SITL boots: engaged coasting, the vehicle slowed by a boot of
    # variable length dives with its stern plane at the limit and too little speed to pitch,
    # and DH_FS_FIN_S latches (it did on a loaded machine); from rest the speed gate holds
    # the depth until the vehicle is up to speed.
    moving = "u_mps = 1.5"
    assert moving in text, "the altitude-step scenario changed: update this"
    text = text.replace(start, "initial = { depth_m = 0.0,").replace(
        moving, "u_mps = 0.0").replace(params, f"params = [{str(remus)!r}]")
    path = directory / "altitude-step-surface.toml"
    path.write_text(text)
    return path


def bathymetry():
    """The scenario's seafloor as a function of the along-track distance (m)."""
    sea = tomllib.loads(SCENARIO.read_text())["bathymetry"]
    assert sea["kind"] == "step" and sea["heading_deg"] == 0.0, sea
    deep, at, step = sea["depth_m"], sea["at_m"], sea["step_m"]
    return (lambda north: deep if north < at else deep - step), at, deep, step


class AltitudeRig(ArduSubRig):
    """An ArduSub rig whose json-physics flies `scenario` (its bathymetry and rangefinder
    give ArduSub rng_1)."""

    def __init__(self, directory, scenario=SCENARIO, **kwargs):
        super().__init__(directory, **kwargs)
        self.scenario = scenario

    def _start(self, run):
        real = ardusub.spawn

        def spawn(argv, *args, **kwargs):
            if len(argv) > 1 and argv[1] == "json-physics":
                argv = [*argv, "--scenario", self.scenario]
            return real(argv, *args, **kwargs)

        ardusub.spawn = spawn
        try:
            super()._start(run)
        finally:
            ardusub.spawn = real

    def north_at(self, t):
        """The true along-track (north) position at vehicle time `t`, interpolated."""
        rows = self.physics.rows()
        return interpolate(self.physics._times, [r["north"] for r in rows], t)

    def true_altitude(self, seafloor):
        """(t, north, true altitude above the seafloor, pitch deg, roll deg) of every truth row."""
        return [(r["t"], r["north"], seafloor(r["north"]) - r["depth"], r["pitch_deg"],
                 r["roll_deg"]) for r in self.physics.rows()]


@pytest.fixture
def altitude_rigs(tmp_path):
    """`ardusub_rigs` with the scenario's physics; skipped, saying why, without ArduSub."""
    launcher()
    made = []

    def make(**kwargs):
        ardusub_params = dict(ARDUSUB_RANGEFINDER)
        ardusub_params.update(kwargs.pop("ardusub", {}))
        rig = AltitudeRig(tmp_path / f"ardusub{len(made)}", ardusub=ardusub_params, **kwargs)
        made.append(rig)
        return rig.start()

    try:
        yield make
    finally:
        for rig in reversed(made):
            rig.close()


def distance_sensors(g):
    """DISTANCE_SENSOR from ArduSub on the ground station's link: the list its hook fills
    with (vehicle time, message)."""
    rows = []

    def hook(m):
        if m.get_type() == "DISTANCE_SENSOR" and m.get_srcComponent() == VEHICLE:
            rows.append((m.time_boot_ms / 1000.0, m))

    g.hooks.append(hook)
    g.set_interval(M.MAVLINK_MSG_ID_DISTANCE_SENSOR, 10)
    return rows


def interpolate(times, values, t):
    i = bisect.bisect_left(times, t)
    if i == 0 or i == len(times):
        return math.nan
    a, b = times[i - 1], times[i]
    return values[i - 1] + (values[i] - values[i - 1]) * (t - a) / (b - a)


def test_ardusub_reports_the_json_range_as_a_downward_distance_sensor(altitude_rigs):
    """ArduSub's rangefinder 1 (SITL type, fed by rng_1) streams DISTANCE_SENSOR downward
    (orientation 25) in cm, within a few cm of the true slant range: 5 m at the start (15 m
    over 20 m)."""
    rig = altitude_rigs(daemon=False)
    g = rig.gcs
    seen = distance_sensors(g)
    g.run_until(g.t + 10)
    assert seen, "no DISTANCE_SENSOR from ArduSub"
    seafloor, _, _, _ = bathymetry()
    truth = rig.true_altitude(seafloor)
    times = [r[0] for r in truth]
    slant = [r[2] / (math.cos(math.radians(r[3])) * math.cos(math.radians(r[4])))
             for r in truth]
    errors = []
    for t, m in seen:
        true = interpolate(times, slant, t)
        if not math.isnan(true):
            errors.append(m.current_distance / 100.0 - true)
    last = seen[-1][1]
    kinds = {(m.orientation, m.min_distance, m.max_distance, m.type, m.id) for _, m in seen}
    rate = (len(seen) - 1) / (seen[-1][0] - seen[0][0])
    print(f"\nArduSub's DISTANCE_SENSOR: {len(seen)} in {seen[-1][0] - seen[0][0]:.1f} s "
          f"({rate:.1f} Hz asked 10): orientation {last.orientation}, id {last.id}, type "
          f"{last.type}, min {last.min_distance} cm, max {last.max_distance} cm, current "
          f"{last.current_distance} cm, covariance {last.covariance}, signal_quality "
          f"{getattr(last, 'signal_quality', None)}, fov {getattr(last, 'horizontal_fov', None)}"
          f"/{getattr(last, 'vertical_fov', None)}, quaternion {getattr(last, 'quaternion', None)}"
          f"; distinct (orient, min, max, type, id): {kinds}; against the true slant range: "
          f"mean {100 * sum(errors) / len(errors):+.2f} cm, RMS {100 * rms(errors):.2f} cm, "
          f"max |{100 * max(map(abs, errors)):.2f}| cm over {len(errors)}")
    assert all(m.orientation == M.MAV_SENSOR_ROTATION_PITCH_270 for _, m in seen)
    assert all(m.min_distance <= m.current_distance < m.max_distance for _, m in seen)
    assert len(errors) > 20
    assert rms(errors) < 0.05
    assert max(map(abs, errors)) < 0.10


def settle_time(samples, goal, band, t_from):
    """The first t >= t_from after which every (t, value) of `samples` stays within `band` of
    `goal` (None if the last one is out)."""
    settled = None
    for t, v in samples:
        if t < t_from:
            continue
        if abs(v - goal) > band:
            settled = None
        elif settled is None:
            settled = t
    return settled


def test_ardusub_altitude_hold_climbs_the_step_and_keeps_off_the_bottom(altitude_rigs, tmp_path):
    """DH_MODE 1, DH_ALT 5, engaged at the surface over the 20 m seafloor as soon as ArduSub
    arms: the daemon dives to 5 m above the bottom and follows it over the 2 m step up (150 m
    along track) and 40 s beyond. From the physics' truth and the daemon's tick log: engaged
    throughout (no FAILSAFE), the true altitude within 20 cm RMS of 5 m over the 40 s before
    the step, back within 30 cm of 5 m within 20 s of it, never below DH_ALT_MIN."""
    rig = altitude_rigs(params=ALTITUDE_PARAMS, scenario=surface_start(tmp_path))
    g = rig.gcs
    seafloor, at_m, deep, step = bathymetry()
    alt_min = g.read_param("DH_ALT_MIN")
    t0 = rig.engage()
    # Past the step: the vehicle's along-track position is the physics'.
    g.wait("the vehicle past the step",
           lambda: rig.physics.rows() and rig.physics.rows()[-1]["north"] >= at_m + 5,
           limit_s=120)
    t_step = next(t for t, north, *_ in rig.true_altitude(seafloor) if north >= at_m)
    t_end = t_step + 40
    g.run_until(t_end)
    truth = [(t, alt) for t, _, alt, *_ in rig.true_altitude(seafloor) if t0 <= t <= t_end]
    ticks = [r for r in rig.ticks(until=t_end) if t0 - 1 < float(r["t"]) <= t_end]
    # From the tick that engaged: t0 is the ground station's time of the ENGAGED STATUSTEXT,
    # which the daemon's own tick clock may run ahead of by a tick or a few (CI once: 92 ms,
    # the ticks in between IDLE).
    engaged = next(i for i, r in enumerate(ticks) if r["state"] == "ENGAGED")
    assert float(ticks[engaged]["t"]) < t0 + 1, (ticks[engaged]["t"], t0)
    ticks = ticks[engaged:]
    states = {r["state"] for r in ticks}
    goals = {}
    for r in ticks:
        goals[r["alt_goal"]] = goals.get(r["alt_goal"], 0) + 1
    failsafes = [x for x in g.texts if x[1] == DAEMON and x[0] >= t0 and "FAILSAFE" in x[2]]
    arrived = settle_time([x for x in truth if x[0] < t_step], 5.0, 0.30, t0)
    before = [alt - 5.0 for t, alt in truth if t_step - 40 <= t < t_step]
    settled = settle_time(truth, 5.0, 0.30, t_step)
    lowest_t, lowest = min(truth, key=lambda x: x[1])
    after = [alt - 5.0 for t, alt in truth if t_step + 20 <= t <= t_end]
    deepest_after = min(alt for t, alt in truth if t >= t_step)
    # The daemon's own picture: its seafloor estimate and its depth against the truth.
    floor_err = [float(r["seafloor_m"]) - seafloor(rig.north_at(float(r["t"])))
                 for r in ticks if t_step - 40 <= float(r["t"]) < t_step]
    depth_err = [float(r["z"]) - rig.physics.depth_at(float(r["t"])) for r in ticks]
    depth_err = [e for e in depth_err if not math.isnan(e)]
    print(f"\naltitude hold over the step on ArduSub: engaged at the surface at {t0:.1f} s, "
          f"within 30 cm of 5 m above the bottom from {arrived - t0:.1f} s later; the step "
          f"({deep:.0f} m -> {deep - step:.0f} m at {at_m:.0f} m along track) at {t_step:.1f} s; "
          f"states {states}, alt_goal ticks {goals}, {len(failsafes)} FAILSAFE texts\n"
          f"true altitude - 5 m: RMS {100 * rms(before):.1f} cm over the 40 s before the step; "
          f"after it lowest {deepest_after:.2f} m, back within 30 cm from +"
          f"{(settled - t_step) if settled is not None else math.nan:.1f} s, RMS "
          f"{100 * rms(after):.1f} cm over [+20, +40] s; lowest altitude engaged {lowest:.2f} m "
          f"at {lowest_t:.1f} s (DH_ALT_MIN {alt_min:.1f}); the daemon's seafloor estimate - "
          f"truth before the step: mean {100 * sum(floor_err) / len(floor_err):+.1f} cm, RMS "
          f"{100 * rms(floor_err):.1f} cm; its depth - true depth: mean "
          f"{100 * sum(depth_err) / len(depth_err):+.1f} cm, max "
          f"|{100 * max(map(abs, depth_err)):.1f}| cm")
    assert states == {"ENGAGED"}, f"{states}: {failsafes}"
    assert not failsafes, failsafes
    assert arrived is not None
    assert len(before) > 1000
    assert rms(before) < 0.20
    assert settled is not None and settled - t_step < 20.0
    assert rms(after) < 0.05
    assert lowest > alt_min


def test_ardusub_altitude_hold_fails_safe_when_the_range_is_lost(altitude_rigs, tmp_path):
    """In the 5 m altitude hold (from the surface, as above), the rangefinder stops for 5 s
    (json-physics' SIM_RNG_FAIL 1: rng_1 -1, which ArduSub's SITL driver takes for NoData; its
    DISTANCE_SENSOR goes on, with current_distance 0, below min_distance): within
    DH_FS_TIMEOUT and a little the daemon says "FAILSAFE: no range for ..." and DH_STATE is 2,
    and it stays in FAILSAFE while there is no range; once the range is back (SIM_RNG_FAIL 0):
    ENGAGED again, DH_STATE 1, and back within 30 cm of 5 m above the bottom."""
    rig = altitude_rigs(params=ALTITUDE_PARAMS, scenario=surface_start(tmp_path))
    g = rig.gcs
    seafloor, at_m, _, _ = bathymetry()
    seen = distance_sensors(g)
    timeout = g.read_param("DH_FS_TIMEOUT")
    recover = g.read_param("DH_FS_RECOVER")
    t0 = rig.engage()
    g.run_until(t0 + 50)
    assert rig.physics.set("SIM_RNG_FAIL", 1) == 1
    failed = rig.physics.truth()["t"]
    t_fs, _, text = g.text("FAILSAFE: no range for", since=failed - 0.5)
    fs_state = g.read_param("DH_STATE")
    g.run_until(failed + 5)
    assert rig.physics.set("SIM_RNG_FAIL", 0) == 0
    back = rig.physics.truth()["t"]
    g.run_until(back + 3)
    end = back + 30
    g.run_until(end)
    again_state = g.read_param("DH_STATE")
    # ArduSub passes on the last reading for a while after the loss (its driver, the link;
    # up to 0.5 s here, longer on a loaded machine): judged from 2 s into the 5 s outage.
    during = [m for t, m in seen if failed + 2.0 < t < back]
    truth = [(t, alt) for t, north, alt, *_ in rig.true_altitude(seafloor)
             if failed - 5 <= t <= end and north < at_m]
    ticks = [r for r in rig.ticks(until=end) if failed - 5 <= float(r["t"]) <= end]
    states = [(float(r["t"]), r["state"]) for r in ticks]
    left = next(t for t, s in states if t >= failed and s != "ENGAGED")
    # Engaged ticks while there was no range (from the failsafe until the range returned).
    engaged_blind = [t for t, s in states if left < t < back and s == "ENGAGED"]
    flips = sum(1 for (_, a), (tb, b) in zip(states, states[1:]) if a != b and left <= tb < back)
    last_blind = max((t for t, s in states if t < back + 0.5 and s != "ENGAGED"), default=left)
    resumed = next(t for t, s in states if t > last_blind and s == "ENGAGED")
    texts_blind = [x[2] for x in g.texts if x[1] == DAEMON and failed <= x[0] < back]
    again = [x for x in g.texts if x[1] == DAEMON and x[0] >= back - 0.5
             and "ENGAGED again" in x[2]]
    settled = settle_time(truth, 5.0, 0.30, resumed)
    worst = max(abs(alt - 5.0) for t, alt in truth if failed <= t <= resumed)
    blind_kinds = {(m.current_distance, m.min_distance, m.max_distance, m.orientation,
                    m.signal_quality) for m in during}
    print(f"\nSIM_RNG_FAIL 1 at {failed:.2f} s: {len(during)} DISTANCE_SENSOR from ArduSub until "
          f"it was cleared, (current, min, max, orientation, signal_quality) in {blind_kinds}; "
          f"tick state {next(s for t, s in states if t == left)!r} from "
          f"+{left - failed:.2f} s (DH_FS_TIMEOUT {timeout:.1f} s), text at "
          f"+{t_fs - failed:.2f} s: {text!r}; DH_STATE {fs_state:.0f}; without a range: "
          f"{len(engaged_blind)} ENGAGED ticks, {flips} state changes, "
          f"{sum('ENGAGED again' in x for x in texts_blind)} 'ENGAGED again' texts "
          f"(DH_FS_RECOVER {recover:.0f} s)\n"
          f"SIM_RNG_FAIL 0 at {back:.2f} s: ENGAGED for good from +{resumed - back:.2f} s "
          f"({again[0][2] if again else None!r}), DH_STATE {again_state:.0f} at the end; the "
          f"altitude off 5 m by {100 * worst:.1f} cm at most meanwhile, back within 30 cm from "
          f"+{(settled - resumed) if settled is not None else math.nan:.1f} s after")
    # ArduSub does not stop DISTANCE_SENSOR on NoData: it goes on at the asked rate with
    # current_distance 0, below min_distance, which the daemon must not take for a range —
    # with now and then a reading from before the loss among them (1 or 2 in 30, in 2 runs
    # of 8 here).
    blank = sum(m.current_distance < m.min_distance for m in during)
    assert during and blank >= 0.9 * len(during), (blank, len(during), blind_kinds)
    assert fs_state == 2
    assert left - failed <= timeout + 0.3
    assert t_fs - failed <= timeout + 0.5
    assert not engaged_blind, (
        f"ENGAGED again without a range: {len(engaged_blind)} ticks, {flips} state changes "
        f"between {left:.2f} and {back:.2f} s")
    assert again_state == 1
    assert resumed - back < recover + 1.0
    assert settled is not None and settled - resumed < 20.0
