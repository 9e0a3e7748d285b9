"""The fins go neutral when the daemon cannot or must not steer: a telemetry stall on the
vehicle (SIM_TLM_STALL) puts them neutral DH_FS_TIMEOUT after the last message, says why,
and the hold resumes when telemetry returns; a disarm makes the daemon IDLE with neutral fins
and no more servo commands, and a re-arm engages it again. Servo positions are the vehicle's
own SERVO_OUTPUT_RAW, times its time_usec. A stall of the daemon itself (SIGSTOP) does not
make it command on the telemetry buffered meanwhile."""

import csv
import os
import signal
import time

from helpers import DAEMON, LIMIT_S, M, VEHICLE

STERN, RUDDER, PROP = "servo9_raw", "servo10_raw", "servo11_raw"
NEUTRAL = 1500


def record(g):
    """(vehicle time, servo9, servo10, servo11) of every SERVO_OUTPUT_RAW, and the vehicle
    time of every ATTITUDE (the stream the daemon's ticks run on)."""
    servos, attitude = [], []

    def hook(m):
        if (m.get_srcSystem(), m.get_srcComponent()) != (VEHICLE, VEHICLE):
            return
        if m.get_type() == "SERVO_OUTPUT_RAW":
            servos.append((m.time_usec / 1e6, getattr(m, STERN), getattr(m, RUDDER),
                           getattr(m, PROP)))
        elif m.get_type() == "ATTITUDE":
            attitude.append(m.time_boot_ms / 1000.0)

    g.hooks.append(hook)
    g.set_interval(M.MAVLINK_MSG_ID_SERVO_OUTPUT_RAW, 50)
    return servos, attitude


def neutral(row):
    return row[1:] == (NEUTRAL, NEUTRAL, NEUTRAL)


def test_a_telemetry_stall_goes_neutral_in_time_and_the_hold_resumes(rigs):
    rig = rigs(depth=10.0)
    g = rig.gcs
    servos, attitude = record(g)
    timeout = g.read_param("DH_FS_TIMEOUT")
    tick = 1.0 / g.read_param("DH_RATE_HZ")
    t0 = rig.engage()
    g.run_until(t0 + 20)
    assert any(r[1] != NEUTRAL for r in servos if r[0] > t0 + 10), "the stern plane works"

    # Two seconds without telemetry. Streams are silent; requests are still answered, so
    # the ground station asks for SERVO_OUTPUT_RAW again as soon as it has read everything
    # that came (asking faster than it reads would overflow its own socket and lose
    # messages, the daemon's STATUSTEXT among them).
    texts_before = len(g.texts)
    stalled_at = len(attitude)
    assert g.set_param("SIM_TLM_STALL", 2.0, component=VEHICLE) == 2.0
    end = time.monotonic() + LIMIT_S
    polls = 0

    def gap_over():
        times = attitude[stalled_at - 1:]
        return any(b - a > 1.0 for a, b in zip(times, times[1:]))

    while not gap_over():
        assert time.monotonic() < end, "the stall did not end"
        g.command(M.MAV_CMD_REQUEST_MESSAGE, M.MAVLINK_MSG_ID_SERVO_OUTPUT_RAW)
        polls += 1
        while g.pump(0.001) is not None:
            pass
    times = attitude[stalled_at - 1:]
    last, back = next((a, b) for a, b in zip(times, times[1:]) if b - a > 1.0)
    during = [r for r in servos if last < r[0] < back]
    assert len(during) > 20, f"{len(during)} answers to {polls} requests during the stall"
    went = next((r[0] for r in during if neutral(r)), None)
    assert went is not None, f"not neutral during the stall: {during[-3:]}"
    late = went - last
    resolution = max(b[0] - a[0] for a, b in zip(during, during[1:]))
    print(f"\nstall of {back - last:.2f} s: fins and propeller neutral {1000 * late:.0f} ms "
          f"after the last ATTITUDE (DH_FS_TIMEOUT {1000 * timeout:.0f} ms, one tick "
          f"{1000 * tick:.0f} ms; {len(during)} samples, largest gap {1000 * resolution:.0f} ms)")
    # The measurement's own uncertainty: the gap between two answers, and 3 ms of wall-clock
    # scheduling on a busy machine (30 ms of vehicle time at x10).
    assert late <= timeout + tick + resolution + 0.003 * rig.speedup
    assert not any(neutral(r) for r in during if r[0] < last + 0.8 * timeout), "too early"
    assert all(neutral(r) for r in during if r[0] >= went), "and stayed neutral"

    why = next((text for _, comp, text in g.texts[texts_before:]
                if comp == DAEMON and "FAILSAFE: telemetry older" in text), None)
    assert why is not None, f"no STATUSTEXT said why: {g.texts[texts_before:]}"
    print(f"STATUSTEXT: {why!r}")
    t_again, _, again = g.text("ENGAGED again", since=back)
    print(f"STATUSTEXT: {again!r} at {t_again - back:.1f} s after telemetry returned")
    g.run_until(t_again + 30)
    assert any(r[1] != NEUTRAL for r in servos if r[0] > t_again), "steering again"
    worst = max(abs(d - 10.0) for _, d in g.depths(t_again + 10, t_again + 30))
    print(f"|depth - 10 m| from 10 s to 30 s after re-engaging <= {100 * worst:.2f} cm")
    assert worst < 0.10


def test_disarm_goes_idle_with_neutral_fins_and_rearm_engages(rigs):
    rig = rigs(depth=10.0)
    g = rig.gcs
    servos, _ = record(g)
    t0 = rig.engage()
    g.run_until(t0 + 15)
    assert g.read_param("DH_STATE") == 1

    t_off = g.t
    g.arm(False)
    g.text("IDLE: disarmed", since=t_off)
    # Neutral is sent three times, 0.1 s of wall time apart (1 s of vehicle time at x10).
    g.run_until(t_off + 5)
    assert neutral(servos[-1]), f"after disarming: {servos[-1]}"
    assert g.read_param("DH_STATE") == 0

    # The operator moves the stern plane by hand. The daemon resends an unchanged command
    # DH_SRV_KEEP_HZ times a (wall) second while it drives the fins: if it still did, the
    # plane would be back at neutral within 30 vehicle seconds (3 s of wall time at x10).
    assert g.command_acked(M.MAV_CMD_DO_SET_SERVO, 9, 1700) == M.MAV_RESULT_ACCEPTED
    t_hand = g.t
    g.run_until(t_hand + 30)
    after = [r[1] for r in servos if r[0] > t_hand + 0.5]
    assert len(after) > 100 and set(after) == {1700}, f"no DO_SET_SERVO from the daemon: {[r for r in servos if r[0] > t_hand - 1][:80]}"

    t_on = g.t
    g.arm(True)
    _, _, text = g.text("ENGAGED", since=t_on)
    assert g.read_param("DH_STATE") == 1
    g.run_until(t_on + 60)
    assert any(r[1] not in (1700, NEUTRAL) for r in servos if r[0] > t_on), "steering again"
    worst = max(abs(d - 10.0) for _, d in g.depths(t_on + 40, t_on + 60))
    print(f"\nre-armed: {text!r}; |depth - 10 m| from 40 s to 60 s after <= "
          f"{100 * worst:.2f} cm")
    assert worst < 0.10


def test_after_the_daemon_stalls_it_commands_from_the_newest_sample(rigs):
    """The daemon stopped (SIGSTOP) beside the SITL at ×20 while 4.1 s of vehicle time pass
    (205 ms of wall time at full speed; longer on a loaded machine): that telemetry waits in
    its socket. It does not command on those samples one tick after the other: the old ones
    are skipped, said once, and the ticks resume from the newest."""
    rig = rigs(depth=10.0, speedup=20)
    g = rig.gcs
    t0 = rig.engage()
    g.run_until(t0 + 30)
    since = g.t
    os.killpg(rig.daemon.pid, signal.SIGSTOP)
    try:
        g.run_until(g.t + 4.1)
    finally:
        os.killpg(rig.daemon.pid, signal.SIGCONT)
    _, _, said = g.text("backlog", since=since)
    g.run_until(g.t + 10)
    rows = [r for r in csv.DictReader(open(sorted(
        p for p in rig.log_dir.glob("*.csv") if "latency" not in p.name)[-1]))]
    walls = [float(r["wall"]) for r in rows]
    gap, at = max((b - a, i + 1) for i, (a, b) in enumerate(zip(walls, walls[1:])))
    burst = sum(1 for w in walls[at:] if w - walls[at] < 0.02)
    print(f"\nstopped {1000 * gap:.0f} ms (wall); ticks in the 20 ms after: {burst}; "
          f"the daemon said: {said!r}")
    assert gap > 0.15
    log = (rig.dir / "daemon.stderr").read_text(errors="replace")
    # The largest backlog said (a loaded machine's own hiccup may have made a small one).
    skipped = max(int(part.split()[0])
                  for part in log.split("telemetry backlog after a stall: ")[1:])
    print(f"skipped {skipped} tick(s) on old samples")
    # Without the skip every buffered sample makes a tick at once (skipped + burst of them).
    assert skipped >= 20 and burst < skipped, (skipped, burst)
