"""The daemon beside a real ArduSub SITL (ArduPilot's own firmware, `ardusub.py`): reached
through ArduSub's routing, holding 5 m and 10 m and the sine as well as on the bundled SITL,
one depth for the daemon and for ArduSub, a buoyancy step, IDLE on disarm, the telemetry-stall
failsafe, the default ±0.2 m barometer noise, and the watchdog script that puts the fins at
trim when the daemon is killed. Skipped, with the reason, without an ArduSub SITL
(`DEPTHHOLD_ARDUSUB`). Every duration is vehicle time; figures are printed."""

import bisect
import math
import re
import statistics
import time

import pytest

from ardusub import SPEEDUP, request_servo_outputs, tick_log
from conftest import param_table
from helpers import DAEMON, M, longest_against_the_plane, rms

TRIM = 1500
# The comparison with the bundled SITL flies at half the suite's speed-up (see its test).
COMPARE_SPEEDUP = SPEEDUP // 2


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
            # The set-point's time once the echo is in: the ground station's clock was not
            # pumped while the last phase was scored, and is current only after this.
            assert g.set_param("DH_DEPTH", depth) == depth
            start = g.t
        g.run_until(start + 120)
        zero = rig.zero(start + 60, start + 120)
        truth = rig.hold_errors(start + 60, start + 120, zero)
        ardusub = [d - depth for t, d in g.truth if start + 60 <= t <= start + 120]
        gap, mean_gap, n = story_gap(rig, start + 60, start + 120)
        ticks = [r for r in rig.ticks(until=start + 120)
                 if start + 60 <= float(r["t"]) <= start + 120]
        stern = std([float(r["stern_deg"]) for r in ticks])
        figures.append((depth, rms(truth), rms(ardusub), gap, stern))
        print(f"\nDH_OUT_MODE {mode}, hold {depth:.0f} m, 60-120 s: truth RMS "
              f"{100 * rms(truth):.2f} cm (max {100 * max(map(abs, truth)):.2f}), ArduSub's "
              f"depth RMS {100 * rms(ardusub):.2f} cm; DH_ZERR vs ArduSub's depth: RMS gap "
              f"{100 * gap:.2f} cm, mean {100 * mean_gap:+.2f} cm ({n} reports); stern std "
              f"{stern:.2f} deg; ArduSub's zero {100 * zero:.1f} cm below the surface",
              end="")
        assert len(truth) > 1000
        assert rms(truth) <= 0.01
        # ArduSub's own depth wanders about ±1 cm over tens of seconds at 10 m (its EKF), and
        # the daemon's alignment follows it: 0.6-1.05 cm RMS there. Bound: 1.2 cm.
        assert rms(ardusub) <= 0.012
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


def sine(t, t_start):
    return 10.0 + 2.0 * math.sin(0.1 * (t - t_start))


@pytest.mark.parametrize("speedup", [SPEEDUP, 1], ids=["fast", "real_time"])
def test_ardusub_tracks_the_sine(ardusub_rigs, speedup):
    """10 + 2 sin(0.1 t) from the surface: the reference converges onto the sine within
    its limits, then one full period (63 s) is scored against the truth and ArduSub's depth;
    at the rig's speed-up and at ArduSub's real time (125 s of wall time)."""
    rig = ardusub_rigs(params={"DH_DEPTH": 10, "DH_TRAJ": 1, "DH_TRAJ_AMP": 2,
                               "DH_TRAJ_OMG": 0.1}, speedup=speedup)
    g = rig.gcs
    t0 = rig.engage()
    start, end = t0 + 60, t0 + 123
    g.run_until(end)
    ticks = [r for r in rig.ticks(until=end) if start <= float(r["t"]) <= end]
    zd = [float(r["z_d"]) for r in ticks]
    assert max(zd) - min(zd) == pytest.approx(4.0, abs=0.05), "the reference is the sine"
    zero = rig.zero(start, end)
    truth = rig.hold_errors(start, end, zero)
    # The reference at ArduSub's own sample times (its GLOBAL_POSITION_INT need not fall on
    # a tick's time_boot_ms), interpolated between the two ticks around it.
    tick_t = [float(r["t"]) for r in ticks]
    ardusub = []
    for t, d in g.truth:
        i = bisect.bisect_left(tick_t, t)
        if start <= t <= end and 0 < i < len(tick_t) and tick_t[i] - tick_t[i - 1] <= 0.05:
            w = (t - tick_t[i - 1]) / (tick_t[i] - tick_t[i - 1])
            ardusub.append(d - (zd[i - 1] + w * (zd[i] - zd[i - 1])))
    gap, mean_gap, n = story_gap(rig, start, end)
    print(f"\nspeed-up {speedup}, sine 10 + 2 sin(0.1 t), one period from 60 s: truth RMS "
          f"{100 * rms(truth):.2f} cm (max {100 * max(map(abs, truth)):.2f}), ArduSub's depth RMS "
          f"{100 * rms(ardusub):.2f} cm ({len(ardusub)} samples); DH_ZERR vs ArduSub's depth: "
          f"RMS gap {100 * gap:.2f} cm, mean {100 * mean_gap:+.2f} cm")
    assert len(truth) > 2000 and len(ardusub) > 20
    assert rms(truth) <= 0.015
    # ArduSub's own depth runs ~50 ms ahead of the physics in motion and wanders ~1 cm (its
    # EKF): 1.1-1.5 cm RMS measured on the sine. Bound: 1.8 cm.
    assert rms(ardusub) <= 0.018
    # In motion the two differ by their timing (ArduSub's estimate leads the physics by
    # about 50 ms, ±1 cm here), not by their zero.
    assert abs(mean_gap) <= 0.01


def test_ardusub_rides_out_a_buoyancy_step(ardusub_rigs):
    """+5 N of buoyancy at the 5 m hold (json-physics' control channel): the adaptive law is
    back within 2 cm of the truth within 60 s."""
    rig = ardusub_rigs()
    g = rig.gcs
    t0 = rig.engage()
    g.run_until(t0 + 70)
    zero = rig.zero(t0 + 50, t0 + 70)
    step = g.t
    assert rig.physics.set("SIM_BUOYANCY", 5) == 5
    g.run_until(step + 80)
    errors = []
    for r in rig.ticks(until=step + 80):
        t = float(r["t"])
        if step <= t <= step + 80:
            errors.append((t, rig.physics.depth_at(t) - zero - float(r["z_d"])))
    peak = max(abs(e) for _, e in errors)
    outside = [t for t, e in errors if abs(e) >= 0.02]
    back = (outside[-1] - step) if outside else 0.0
    late = max(abs(e) for t, e in errors if t >= step + 60)
    print(f"\n+5 N buoyancy at 5 m: peak {100 * peak:.1f} cm, within 2 cm for good {back:.1f} s "
          f"later; |error| 60-80 s after <= {100 * late:.2f} cm")
    assert back <= 60.0
    assert late < 0.02


def test_ardusub_answers_timesync_and_the_measured_loop_delay_keeps_the_hold(ardusub_rigs):
    """DH_LAG_S -1: the daemon measures its loop delay with TIMESYNC (ArduSub stamps the
    request when it reads it) and runs the laws on the state predicted over it. On this
    local link the delay is small, and the hold is as good as without the predictor."""
    rig = ardusub_rigs(params={"DH_LAG_S": -1})
    g = rig.gcs
    t0 = rig.engage()
    _, _, text = g.text("loop delay", since=t0 - 5)
    lag_ms = float(text.split("loop delay ")[1].split(" ms")[0])
    g.run_until(t0 + 70)
    zero = rig.zero(t0 + 50, t0 + 70)
    errors = rig.hold_errors(t0 + 30, t0 + 70, zero)
    print(f"\nDH_LAG_S -1 on ArduSub: {text!r}; 5 m hold RMS {100 * rms(errors):.2f} cm "
          f"over {len(errors)} ticks")
    assert 0.0 <= lag_ms < 200.0, text
    assert len(errors) > 1000
    assert rms(errors) < 0.01


def test_ardusub_telemetry_stall_goes_neutral_and_the_hold_resumes(ardusub_rigs):
    """The link from ArduSub to the daemon goes silent for 3 s (a relay on SERIAL1 drops
    it; the daemon's commands still get through): the fins and propeller are at trim within
    DH_FS_TIMEOUT and a tick of the last message, a STATUSTEXT says why, and the hold resumes
    once telemetry is back. At ×4: without telemetry the daemon ages its data at the
    speed-up it measured, and at ×8 ArduSub's lockstep wanders between ×4 and ×14 from one
    half second to the next on two cores (trim 0.6–0.9 s of vehicle time after the last
    message, 75–110 ms of wall time); at ×4 it keeps its pace."""
    rig = ardusub_rigs(relay=True, speedup=4)
    g = rig.gcs
    servos = request_servo_outputs(g)
    timeout = g.read_param("DH_FS_TIMEOUT")
    tick = 1.0 / g.read_param("DH_RATE_HZ")
    t0 = rig.engage()
    g.run_until(t0 + 60)
    assert any(r[1] != TRIM for r in servos if r[0] > t0 + 10), "the stern plane works"
    texts_before = len(g.texts)
    rig.relay.stall(True)
    began = rig.physics.truth()["t"]
    g.run_until(began + 3.0)
    rig.relay.stall(False)
    # The silence as the daemon had it, in ArduSub's time: its last tick before and its first
    # after (the relay's switch, the physics and this ground station's clock are wall
    # milliseconds apart, each behind its own queue).
    times = [float(r["t"]) for r in rig.ticks(until=rig.physics.truth()["t"] + 1.0)]
    last, back = next((a, b) for a, b in zip(times, times[1:]) if b > began + 1.0)
    assert back - last > 2.0, f"no silence around {began:.2f} s: {last:.3f} .. {back:.3f}"
    g.run_until(back)
    during = [r for r in servos if last < r[0] < back]
    went = next((r[0] for r in during if r[1:] == (TRIM, TRIM, TRIM)), None)
    assert went is not None, (f"not at trim during the stall ({last:.3f} .. {back:.3f} s): "
                              f"{during[-3:]}; outputs seen last {servos[-3:]}")
    resolution = max(b[0] - a[0] for a, b in zip(during, during[1:]))
    late = went - last
    print(f"\nstall of {back - last:.2f} s ({rig.relay.dropped} datagrams dropped): fins and "
          f"propeller at trim {1000 * late:.0f} ms after the last message (DH_FS_TIMEOUT "
          f"{1000 * timeout:.0f} ms, a tick {1000 * tick:.0f} ms, SERVO_OUTPUT_RAW every "
          f"{1000 * resolution:.0f} ms at most)")
    # Wall-clock slack, in vehicle time: 80 ms of scheduling for the relay, the daemon and
    # ArduSub on two cores beside pytest, and the daemon's measure of the speed-up it ages
    # silence at (the lockstep's pace wanders by a tenth). 420-585 ms in quiet runs; in loaded
    # CI runs 640 ms and 745 ms (56 ms of wall time past the timeout and a tick).
    assert late <= timeout + tick + resolution + 0.080 * rig.speedup, (
        f"{1000 * late:.0f} ms of vehicle time, {1000 * (late - timeout - tick) / rig.speedup:.0f} "
        f"ms of wall time past DH_FS_TIMEOUT and a tick")
    assert all(r[1:] == (TRIM, TRIM, TRIM) for r in during if r[0] >= went + tick)
    why = next((text for _, comp, text in g.texts[texts_before:]
                if comp == DAEMON and "FAILSAFE: telemetry older" in text), None)
    assert why is not None, f"no STATUSTEXT said why: {g.texts[texts_before:]}"
    t_again, _, _ = g.text("ENGAGED again", since=back)
    g.run_until(t_again + 40)
    zero = rig.zero(t_again + 20, t_again + 40)
    worst = max(map(abs, rig.hold_errors(t_again + 20, t_again + 40, zero)))
    print(f"ENGAGED again {t_again - back:.1f} s after telemetry returned; |error| 20-40 s "
          f"after <= {100 * worst:.2f} cm")
    assert worst < 0.05


def test_ardusub_a_jammed_stern_plane_latches_the_fins_at_trim_and_the_propeller_off(ardusub_rigs):
    """The stern plane jams at +5 degrees (json-physics' SIM_FIN_STUCK 2) in a 5 m hold of a
    vehicle trimmed 3.34 N light: within DH_FS_FIN_S and a few ticks the daemon says why and
    latches FAILSAFE; ArduSub's outputs go to trim, the propeller's too, and the vehicle rises
    on its buoyancy."""
    rig = ardusub_rigs()
    g = rig.gcs
    servos = request_servo_outputs(g)
    t0 = rig.engage()
    assert rig.physics.set("SIM_BUOYANCY", 3.34) == pytest.approx(3.34)
    g.run_until(t0 + 60)
    assert rig.physics.set("SIM_FIN_JAM_DEG", 5) == 5
    assert rig.physics.set("SIM_FIN_STUCK", 2) == 2
    jam = rig.physics.truth()["t"]
    # The STATUSTEXT comes in chunks: its first names the failsafe, a later one the parameter.
    t_latch, _, _ = g.text("FAILSAFE latched: stern plane", since=jam - 0.5)
    g.text("DH_FS_FIN_S", since=t_latch)
    g.run_until(t_latch + 60)
    # Read after the run: the physics' truth log may not have reached the latch yet.
    z_latch = rig.physics.depth_at(t_latch)
    z_end = rig.physics.depth_at(t_latch + 59)
    deepest = max(rig.physics.depth_at(t_latch + 0.5 * k) for k in range(118))
    after = [r for r in servos if r[0] >= t_latch + 0.5]
    # The share of the plane's moment the daemon's pitch model found missing (a jam: most).
    said = " ".join(x[2].removeprefix("DH: ") for x in g.texts
                    if x[1] == DAEMON and t_latch <= x[0] <= t_latch + 1)
    share = re.search(r"(\d+) % of its moment missing", said)
    print(f"\njammed at +5 deg: latched {t_latch - jam:.1f} s after, "
          f"{share and share.group(1)} % of the moment missing; depth "
          f"{z_latch:.2f} m then, deepest {deepest:.2f} m, {z_end:.2f} m 59 s later; "
          f"{len(after)} SERVO_OUTPUT_RAW after, all at trim: "
          f"{all(r[1:] == (TRIM, TRIM, TRIM) for r in after)}")
    assert t_latch - jam < 5.0
    assert share and int(share.group(1)) > 50, said
    assert len(after) > 100 and all(r[1:] == (TRIM, TRIM, TRIM) for r in after), after[:3]
    assert deepest < z_latch + 5.0
    assert z_end < z_latch - 1.0


@pytest.mark.parametrize("mode", [0, 2], ids=["do_set_servo", "script"])
def test_ardusub_watchdog_puts_the_fins_at_trim_when_the_daemon_is_killed(ardusub_rigs, mode):
    """depthhold-watchdog.lua on ArduSub: the daemon is killed (SIGKILL: no neutral from it)
    diving from 3 m to 20 m with the stern plane past +10 degrees; SERVO_OUTPUT_RAW is at trim
    within DHW_TIMEOUT + 100 ms, a STATUSTEXT says so; a new daemon gets the fins back."""
    # A brisk start of the dive (DH_DZ_ACC, DH_DZ_JERK) deflects the stern plane well past 10
    # degrees.
    rig = ardusub_rigs(params={"DH_DEPTH": 3, "DH_OUT_MODE": mode, "DH_DZ_ACC": 0.5,
                               "DH_DZ_JERK": 1.0}, scripts=True)
    g = rig.gcs
    servos = request_servo_outputs(g)
    g.text("DHW: depthhold watchdog running", component=1, limit_s=30)
    timeout = g.read_param("DHW_TIMEOUT", component=1) / 1000.0
    t0 = rig.engage()
    g.run_until(t0 + 40)
    assert g.set_param("DH_DEPTH", 20) == 20
    ten_degrees = TRIM + round(10 * 1527.9 * math.pi / 180)
    g.wait("the stern plane past +10 degrees",
           lambda: servos and servos[-1][1] >= ten_degrees and servos[-1][0] > t0 + 40)
    # The vehicle's clock at the kill: the physics' (ArduSub's clock is its timestamp); the
    # ground station's latest message can be a few wall milliseconds old.
    stern = servos[-1][1]
    rig.kill_daemon()
    killed = rig.physics.truth()["t"]
    g.run_until(killed + timeout + 2)
    went = next((r[0] for r in servos if r[0] > killed and r[1:] == (TRIM, TRIM, TRIM)), None)
    autopilot_texts = [x for x in g.texts if x[1] == 1 and ("DHW" in x[2] or "Lua" in x[2])]
    assert went is not None, f"not at trim: {servos[-3:]}; {autopilot_texts}"
    t_text, _, text = g.text("DHW: depthhold silent", component=1, since=killed)
    print(f"\nDH_OUT_MODE {mode}: killed with the stern at {stern} us; trim "
          f"{1000 * (went - killed):.0f} ms later (DHW_TIMEOUT {1000 * timeout:.0f} ms): {text!r}")
    assert went - killed <= timeout + 0.1
    assert all(r[1:] == (TRIM, TRIM, TRIM) for r in servos if r[0] >= went)
    # Back: a new daemon (still DH_ENABLE 1, armed) steers again.
    restart = g.t
    rig.start_daemon()
    g.text("DHW: depthhold is back", component=1, since=restart)
    g.run_until(g.t + 10)
    assert any(r[1] != TRIM for r in servos if r[0] > restart), "steering again"


def test_ardusub_default_barometer_noise_degrades_gracefully(ardusub_rigs):
    """ArduPilot SITL's own default for baro 2, ±0.2 m of uniform noise (11.5 cm std, ten
    times a Bar30's): the depth filter measures the noise and neither takes it for glitches
    nor shakes the fins with it; the hold is worse, and its figure is printed."""
    rig = ardusub_rigs(ardusub={"SIM_BAR2_RND": 0.2})
    g = rig.gcs
    t0 = rig.engage()
    g.run_until(t0 + 90)
    zero = rig.zero(t0 + 60, t0 + 90)
    truth = rig.hold_errors(t0 + 60, t0 + 90, zero)
    ticks = [r for r in rig.ticks(until=t0 + 90) if t0 + 60 <= float(r["t"]) <= t0 + 90]
    glitches = int(ticks[-1]["glitches"])
    noise = float(ticks[-1]["z_noise"])
    stern = std([float(r["stern_deg"]) for r in ticks])
    ardusub = [d - 5.0 for t, d in g.truth if t0 + 60 <= t <= t0 + 90]
    print(f"\nSIM_BAR2_RND 0.2, hold 5 m, 60-90 s: truth RMS {100 * rms(truth):.2f} cm, "
          f"ArduSub's depth RMS {100 * rms(ardusub):.2f} cm; measured noise "
          f"{100 * noise:.1f} cm; {glitches} samples rejected in all; stern std {stern:.2f} deg")
    assert 0.09 < noise < 0.14, "the filter measured the sensor's noise"
    assert glitches < 20, "no glitch storm"
    assert stern < 2.0, "no fin chatter"
    assert rms(truth) < 0.05


def percentile(values, q):
    ordered = sorted(values)
    return ordered[min(len(ordered) - 1, int(q * len(ordered)))]


@pytest.mark.parametrize("mode", [0, 2], ids=["do_set_servo", "script"])
def test_ardusub_holds_at_real_time(ardusub_rigs, mode):
    """The 5 m hold at speed-up 1 (ArduSub's real time; 85 s of wall time), in both output
    modes, with what the daemon costs there: its CPU share and its tick latency (printed;
    `depthhold-sitl bench` is where those are measured against targets)."""
    # The script mode is the daemon on a link of its own, as it would be on SERIAL1: it also
    # stops what it does not read there (DH_TLM_TRIM 1).
    params = {"DH_OUT_MODE": mode, "DH_TLM_TRIM": 1 if mode == 2 else 0}
    rig = ardusub_rigs(speedup=1, params=params, scripts=mode == 2)
    g = rig.gcs
    status = []
    g.hooks.append(lambda m: m.get_type() == "SYS_STATUS" and m.get_srcComponent() == 1
                   and status.append(g.t))
    t0 = rig.engage()
    g.run_until(t0 + 50)
    wall, cpu = time.monotonic(), rig.daemon_cpu_s()
    g.run_until(t0 + 80)
    share = 100 * (rig.daemon_cpu_s() - cpu) / (time.monotonic() - wall)
    zero = rig.zero(t0 + 50, t0 + 80)
    truth = rig.hold_errors(t0 + 50, t0 + 80, zero)
    ardusub = [d - 5.0 for t, d in g.truth if t0 + 50 <= t <= t0 + 80]
    gap, mean_gap, _ = story_gap(rig, t0 + 50, t0 + 80)
    handed, sent = rig.latencies_us(t0 + 50, t0 + 80)
    print(f"\nspeed-up 1, DH_OUT_MODE {mode}, hold 5 m, 50-80 s: truth RMS "
          f"{100 * rms(truth):.2f} cm, ArduSub's depth RMS {100 * rms(ardusub):.2f} cm; "
          f"DH_ZERR vs ArduSub's depth: RMS gap {100 * gap:.2f} cm, mean {100 * mean_gap:+.2f} "
          f"cm; daemon CPU {share:.2f} % of a core; ATTITUDE in -> fin commands handed "
          f"to the socket p50/p99 {percentile(handed, 0.5):.0f}/{percentile(handed, 0.99):.0f} "
          f"us, -> sent {percentile(sent, 0.5):.0f}/{percentile(sent, 0.99):.0f} us "
          f"({len(sent)} ticks)")
    assert len(sent) > 1000, "the daemon logged its ticks' latency"
    if mode == 2:
        # Stopped on the daemon's link (SERIAL1) only: the ground station still has it.
        log = (rig.dir / "daemon.stderr").read_text()
        assert "SYS_STATUS (id 1) stopped on this link" in log
        assert sum(t0 + 50 <= t <= t0 + 80 for t in status) >= 30, "SYS_STATUS on SERIAL0"
    assert rms(truth) <= 0.01
    assert rms(ardusub) <= 0.01
    assert gap <= 0.01


def hold_then_sine(g, t0, truth_at, ticks):
    """Hold 10 m from the surface, scored 60-180 s after engaging; then the sine
    10 + 2 sin(0.1 t), scored over two periods from 20 s after it starts. The truth RMS of
    each against the daemon's own reference, and the stern-plane standard deviation."""
    g.run_until(t0 + 180)
    t_sine = g.t
    assert g.set_param("DH_TRAJ", 1) == 1
    g.run_until(t_sine + 146)
    figures, errors_all, stern_all = {}, [], []
    for name, (a, b) in {"hold": (t0 + 60, t0 + 180), "sine": (t_sine + 20, t_sine + 146)}.items():
        rows = [r for r in ticks(b) if a <= float(r["t"]) <= b and r["state"] == "ENGAGED"]
        errors = [truth_at(float(r["t"])) - float(r["z_d"]) for r in rows]
        errors = [e for e in errors if not math.isnan(e)]
        assert len(errors) > 1000, f"{name}: {len(errors)} ticks scored"
        stern = [float(r["stern_deg"]) for r in rows]
        figures[name] = (rms(errors), std(stern))
        errors_all += errors
        stern_all += stern
    figures["both"] = (rms(errors_all), std(stern_all))
    return figures


def test_ardusub_and_the_bundled_sitl_give_the_same_figures(ardusub_rigs, rigs):
    """The same daemon test on both vehicles at the same speed-up (hold 10 m, then the
    sine): the figures of the bundled SITL are within 30 % of the real ArduSub's. At half
    the suite's speed-up: the daemon's scheduling delay on a loaded machine is vehicle time
    multiplied by the speed-up, and at 8x it moved ArduSub's figure by up to +40 % (0.56 ->
    0.70-0.79 cm with two other busy processes) while the lighter bundled run kept its own."""
    params = {"DH_DEPTH": 10, "DH_TRAJ_AMP": 2, "DH_TRAJ_OMG": 0.1}
    real = ardusub_rigs(params=params, speedup=COMPARE_SPEEDUP)
    t0 = real.engage()
    zero = {}

    def real_truth(t):
        if "z" not in zero:
            zero["z"] = real.zero(t0 + 60, t0 + 180)
        return real.physics.depth_at(t) - zero["z"]

    ardusub = hold_then_sine(real.gcs, t0, real_truth, lambda t: real.ticks(until=t))
    ours_rig = rigs(params=params, speedup=real.speedup)
    t1 = ours_rig.engage()
    ours_rig.gcs.set_interval(M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT, 50)
    ours = hold_then_sine(ours_rig.gcs, t1, ours_rig.gcs.depth_at,
                          lambda t: tick_log(ours_rig.log_dir, ours_rig.gcs, t))
    print()
    for name in ("hold", "sine", "both"):
        (a, sa), (b, sb) = ardusub[name], ours[name]
        print(f"{name}: truth RMS ArduSub {100 * a:.2f} cm, bundled SITL {100 * b:.2f} cm "
              f"(ratio {b / a:.2f}); stern std {sa:.2f} vs {sb:.2f} deg")
    # Over the whole scored flight (one run of each: ArduSub's own randomness moves a
    # single phase's figure by ±25 % from run to run).
    (a, sa), (b, sb) = ardusub["both"], ours["both"]
    assert 0.7 <= b / a <= 1.3, f"truth RMS {b:.4f} against ArduSub's {a:.4f}"
    assert 0.7 <= sb / sa <= 1.3, f"stern std {sb:.2f} against ArduSub's {sa:.2f}"


def test_ardusub_holds_while_the_speed_is_changed_in_mid_hold(ardusub_rigs):
    """DH_U0 alone, set through ArduSub from the ground station in mid-hold, 1.54 -> 1.0 ->
    2.0 m/s: the depth stays within 3 cm by the physics' truth, the vehicle flies each speed,
    and nothing fails safe."""
    rig = ardusub_rigs()
    g = rig.gcs
    t0 = rig.engage()
    g.run_until(t0 + 60)
    phases = [("1.54", t0 + 40, t0 + 60)]
    for speed in (1.0, 2.0):
        assert g.set_param("DH_U0", speed) == speed
        start = g.t
        g.run_until(start + 100)
        phases.append((f"{speed}", start, start + 100))
    zero = rig.zero(t0 + 40, g.t)
    figures = []
    for name, start, end in phases:
        errors = rig.hold_errors(start, end, zero)
        rows = [r for r in rig.physics.rows() if end - 40 <= r["t"] <= end]
        u = statistics.fmean(r["u"] for r in rows)
        figures.append((name, max(map(abs, errors)), rms(errors), u))
        assert len(errors) >= 0.9 * 50 * (end - start), f"{name}: {len(errors)} ticks"
    print("\n" + "; ".join(f"DH_U0 {n}: worst {100 * w:.2f} cm, RMS {100 * r:.2f} cm, "
                           f"u {u:.3f} m/s" for n, w, r, u in figures))
    for name, worst, _, u in figures:
        assert worst < 0.03, figures
        assert abs(u - float(name)) < 0.05, figures
    # A latched failsafe is the hold's; a telemetry one can be the loaded machine's.
    assert not [x for x in g.texts if x[0] >= t0 and "FAILSAFE latched" in x[2]], g.texts


def test_ardusub_a_vehicle_too_heavy_for_its_speed_is_told_and_sped_up_without_a_latch(
        ardusub_rigs):
    """6 N heavy at 1.0 m/s behind the real ArduSub: the hold disengaged for 2 s while the
    vehicle is made heavy and DH_U0 set to 1.0, then engaged again at 5 m. The stern plane at
    its limit does not carry it: the nose turns against the plane for seconds, as behind a
    jammed one, and the fin check (DH_FS_FIN_S 2 s, as shipped) finds the plane's moment on
    its pitch model — no latch (before, fins neutral and the propeller stopped: it sank). The
    daemon says the trim in numbers and, with DH_SPD_AUTO 1, flies faster (within DH_U_MAX)
    and holds."""
    rig = ardusub_rigs(params={"DH_SPD_AUTO": 1})
    g = rig.gcs
    t0 = rig.engage()
    g.run_until(t0 + 60)
    assert g.set_param("DH_ENABLE", 0) == 0
    assert rig.physics.set("SIM_BUOYANCY", -6.0) == pytest.approx(-6.0)
    assert g.set_param("DH_U0", 1.0) == 1.0
    g.run_until(g.t + 2)
    assert g.set_param("DH_ENABLE", 1) == 1
    t1 = g.t
    t_told, _, told = g.text("the stern plane trims at", since=t1, limit_s=120)
    g.run_until(t_told + 150)
    said = " ".join(x[2].removeprefix("DH: ") for x in g.texts if x[0] >= t_told - 1)
    longest = longest_against_the_plane(rig.ticks(until=g.t), t1, 15.0)
    zero = rig.zero(g.t - 60, g.t)
    errors = rig.hold_errors(g.t - 60, g.t, zero)
    rows = [r for r in rig.physics.rows() if g.t - 60 <= r["t"] <= g.t]
    u = statistics.fmean(r["u"] for r in rows)
    print(f"\n{told!r} {t_told - t1:.0f} s after engaging; the plane at its limit with the "
          f"pitch against it for {longest:.1f} s; last 60 s: RMS {100 * rms(errors):.2f} "
          f"cm, worst {100 * max(map(abs, errors)):.2f} cm at {u:.3f} m/s")
    assert longest >= 2.0, f"premise: {longest} s against the plane (DH_FS_FIN_S 2 s)"
    assert "at 1.00 m/s" in told and "raise DH_U0 to" in said and "DH_SPD_AUTO" in said, said
    assert len(errors) >= 0.9 * 50 * 60, f"{len(errors)} ticks"
    assert 1.15 < u <= 2.0, u
    assert rms(errors) < 0.03
    assert not [x for x in g.texts if x[0] >= t0 and "FAILSAFE latched" in x[2]], g.texts
