"""The daemon on ArduSub's SERIAL1 as a serial line (`depthhold-sitl uart` between two
pseudo-terminals, ArduSub's `uart:` on one end, `depthhold run --connect serial:…` on the
other), as a companion computer wired to a Pixhawk's TELEM2 or its USB port: the hold at
57 600 (ArduSub's default), 115 200, 921 600 baud and unlimited (USB-like), with what each way
carries, what ArduSub delivers per message and the command-to-fin delay; bit errors on a long
cable; signing on the serial link. ArduSub limits its own output to the baud in its own time
(SIM_BAUDLIMIT_EN 1), as a real UART does; the line paces the daemon's side at the same rate
in vehicle time (`--speedup`). Every duration is vehicle time. Skipped, with the reason,
without an ArduSub SITL."""

import bisect
import collections
import hashlib
import os
import statistics

import pytest

from helpers import DAEMON, rms

HOLD_S = 60.0
SCORED_FROM = 30.0


def line_traffic(rig, vehicle_s):
    """Per sender: bytes per vehicle second and {message: Hz} over the whole run, from the
    line's capture (every byte it carried)."""
    from pymavlink.dialects.v20 import ardupilotmega as mav

    out = {}
    for side in ("autopilot", "companion"):
        data = (rig.dir / "line" / f"{side}.bin").read_bytes()
        parser = mav.MAVLink(None)
        parser.robust_parsing = True
        counts = collections.Counter()
        for i in range(0, len(data), 4096):
            for m in parser.parse_buffer(data[i:i + 4096]) or []:
                if m.get_type() != "BAD_DATA":
                    counts[m.get_type()] += 1
        out[side] = (len(data) / vehicle_s, {k: v / vehicle_s for k, v in counts.items()})
    return out


def command_delay_ms(rig, t0, t1):
    """Vehicle milliseconds from a tick's stern command (the daemon's tick log) to the stern
    servo output reaching the physics at that value (its truth log): median and 95th
    percentile over the ticks in [t0, t1] that changed the command."""
    truth = rig.physics.rows()
    times = [r["t"] for r in truth]
    delays = []
    last = None
    for r in rig.ticks(until=t1):
        t, pwm = float(r["t"]), int(r["pwm_s"])
        if not (t0 <= t <= t1) or r["state"] != "ENGAGED" or pwm == last:
            last = pwm
            continue
        last = pwm
        i = bisect.bisect_left(times, t)
        for row in truth[i:]:
            if row["t"] > t + 0.5:
                break
            if abs(row["pwm_s"] - pwm) <= 1:
                delays.append(1000 * (row["t"] - t))
                break
    assert len(delays) > 50, f"{len(delays)} stern commands traced to the physics"
    delays.sort()
    return statistics.median(delays), delays[int(0.95 * (len(delays) - 1))]


def hold(rig):
    """Engage, hold 5 m for HOLD_S; the truth errors over the scored part and the line's
    figures."""
    g = rig.gcs
    t0 = rig.engage()
    s0, v0 = rig.uart.stats(), g.t
    g.run_until(t0 + HOLD_S)
    s1, v1 = rig.uart.stats(), g.t
    zero = rig.zero(t0 + SCORED_FROM, t0 + HOLD_S)
    truth = rig.hold_errors(t0 + SCORED_FROM, t0 + HOLD_S, zero)
    vehicle = v1 - v0
    per_s = {d: (s1[d]["bytes"] - s0[d]["bytes"]) / vehicle
             for d in ("autopilot_to_companion", "companion_to_autopilot")}
    return t0, truth, per_s


@pytest.mark.parametrize("baud", [57600, 115200, 921600, 0],
                         ids=["57600", "115200", "921600", "usb"])
def test_ardusub_serial_holds_at_every_baud(ardusub_rigs, baud):
    rig = ardusub_rigs(serial=baud, scripts=True, params={"DH_OUT_MODE": 2})
    g = rig.gcs
    t0, truth, per_s = hold(rig)
    line = baud / 10 if baud else float("inf")
    down, up = per_s["autopilot_to_companion"], per_s["companion_to_autopilot"]
    traffic = line_traffic(rig, g.t)
    delivered = traffic["autopilot"][1]
    median, p95 = command_delay_ms(rig, t0 + SCORED_FROM, t0 + HOLD_S)
    texts = [t for _, c, t in g.texts if c == DAEMON]
    print(f"\nserial {baud or 'unlimited'}: hold 5 m truth RMS {100 * rms(truth):.2f} cm "
          f"(max {100 * max(map(abs, truth)):.2f}); ArduSub→daemon {down:.0f} B/s "
          f"({100 * down / line:.0f} % of the line), daemon→ArduSub {up:.0f} B/s "
          f"({100 * up / line:.0f} %) per vehicle second; delivered ATTITUDE "
          f"{delivered.get('ATTITUDE', 0):.1f} Hz, SCALED_PRESSURE2 "
          f"{delivered.get('SCALED_PRESSURE2', 0):.1f} Hz, LOCAL_POSITION_NED "
          f"{delivered.get('LOCAL_POSITION_NED', 0):.1f} Hz, {len(delivered)} kinds; "
          f"stern command → servo output {median:.0f} ms median, {p95:.0f} ms p95")
    plan = [t for t in texts if t.startswith("DH: serial ")]
    print("   ", plan)
    assert len(truth) > 500
    assert rms(truth) <= 0.01
    # A clean line: nothing damaged, nobody taken for a second source, no failsafe once
    # engaged (armed before the first telemetry, the daemon starts in a failsafe: not the
    # line's).
    bad = [t for when, c, t in g.texts if c == DAEMON and when > t0
           and ("damaged" in t or "second source" in t or "FAILSAFE" in t)]
    assert not bad, bad
    # The control rate's telemetry arrives whole at every baud (ArduSub's own throttling
    # would show here).
    assert delivered.get("ATTITUDE", 0) >= 45 and delivered.get("SCALED_PRESSURE2", 0) >= 45
    if baud:
        assert plan and "carries" in plan[0], texts
        assert max(down, up) < 0.95 * line


def test_ardusub_serial_bit_errors_are_counted_and_the_hold_is_kept(ardusub_rigs):
    """A long cable at 57 600 baud, one bit in 10⁵ flipped each way: the frames the
    checksum drops are counted and said, the losses are not taken for a second source, and
    the hold is as good."""
    rig = ardusub_rigs(serial=57600, scripts=True, params={"DH_OUT_MODE": 2},
                       bit_errors=1e-5)
    _, truth, _ = hold(rig)
    g = rig.gcs
    texts = [t for _, c, t in g.texts if c == DAEMON]
    damaged = [t for t in texts if "damaged" in t]
    stats = rig.uart.stats()
    flipped = sum(stats[d]["bits_flipped"]
                  for d in ("autopilot_to_companion", "companion_to_autopilot"))
    print(f"\n57600 baud, bit error rate 1e-5: {flipped} bits flipped; hold 5 m truth RMS "
          f"{100 * rms(truth):.2f} cm; the daemon said: {damaged[:2]}")
    assert flipped > 10
    assert damaged, texts
    assert not [t for t in texts if "second source" in t], texts
    assert rms(truth) <= 0.01


PASSPHRASE = "depthhold on TELEM2"


def test_ardusub_serial_link_is_signed_and_an_unkeyed_daemon_is_not_heard(ardusub_rigs,
                                                                           tmp_path):
    """Signing on the serial link (115 200 baud: signed, the default traffic does not fit
    57 600 and is fitted to 34 Hz there, said at start): ArduSub keyed (SETUP_SIGNING from
    the ground station), the daemon with the same key holds as well; a daemon without it is
    not heard — its HEARTBEAT never reaches the ground station, and the fins are never
    driven from trim."""
    key_path = tmp_path / "signing.key"
    key_path.write_text(PASSPHRASE + "\n")
    os.chmod(key_path, 0o600)
    key = hashlib.sha256(PASSPHRASE.encode()).digest()
    rig = ardusub_rigs(serial=115200, scripts=True, params={"DH_OUT_MODE": 2},
                       signing_key=(key_path, key))
    g = rig.gcs
    hb = g.recv("HEARTBEAT", lambda m: m.get_srcComponent() == DAEMON)
    assert hb.get_signed(), "the daemon's HEARTBEAT, from the serial link, is signed"
    _, truth, _ = hold(rig)
    print(f"\nsigned serial link at 115200: hold 5 m truth RMS {100 * rms(truth):.2f} cm")
    assert rms(truth) <= 0.01

    # The control: the same keyed ArduSub, a daemon without the key.
    unkeyed = ardusub_rigs(serial=115200, scripts=True, params={"DH_OUT_MODE": 2},
                           signing_key=(None, key), daemon=False)
    g = unkeyed.gcs
    unkeyed.start_daemon(wait=False)
    unkeyed.arm()
    t0 = g.t
    g.run_until(t0 + 20)
    assert g.daemon_heartbeats == 0, "an unsigned HEARTBEAT got through ArduSub"
    truth = unkeyed.physics.rows()
    stern = {r["pwm_s"] for r in truth if r["t"] > t0 + 5}
    print(f"unkeyed daemon: stern outputs at the physics {sorted(stern)} µs")
    # 0: the output was never driven; 1500: trim.
    assert stern and stern <= {0, 1500}, f"ArduSub obeyed unsigned fin commands: {stern}"


def test_ardusub_usb_unplugged_and_back_fins_at_trim_then_the_hold_resumes(ardusub_rigs):
    """The companion's USB device vanishes for 4 s of vehicle time (an autopilot's USB port
    resetting) and comes back at the same path: ArduSub's watchdog script holds the fins and
    the propeller at trim while the daemon is silent, the daemon opens the device again,
    and the hold resumes."""
    rig = ardusub_rigs(serial=0, scripts=True, params={"DH_OUT_MODE": 2})
    g = rig.gcs
    t0 = rig.engage()
    g.run_until(t0 + 40)
    t_out = g.t
    rig.uart.unplug()
    g.run_until(t_out + 4)
    rig.uart.replug()
    t_back = g.t
    t_silent, _, said = g.text("silent", component=1, since=t_out)
    g.run_until(t_back + 60)
    rig.ticks(until=t_back + 60)
    rows = rig.physics.rows()
    during = {(r["pwm_s"], r["pwm_t"]) for r in rows if t_silent + 0.1 <= r["t"] <= t_back}
    print(f"\nunplugged at {t_out:.1f} s for 4 s; the watchdog at {t_silent:.1f} s: {said!r}; "
          f"outputs while unplugged {sorted(during)}")
    assert during and during <= {(1500.0, 1500.0)}, during
    log = (rig.dir / "daemon.stderr").read_text(errors="replace")
    assert log.count("link connected") >= 2, "the device was opened again"
    zero = rig.zero(t_back + 30, t_back + 60)
    truth = rig.hold_errors(t_back + 30, t_back + 60, zero)
    print(f"after the replug: hold truth RMS {100 * rms(truth):.2f} cm")
    assert len(truth) > 500
    assert rms(truth) <= 0.01


def test_ardusub_serial_a_full_line_is_said_with_what_to_set(ardusub_rigs):
    """At 57 600 with DH_TLM_TRIM 0 (the autopilot's every default stream on the daemon's
    port, as before the daemon fitted itself) ArduSub fills the line: the daemon says so once,
    naming DH_TLM_TRIM 1, and what ArduSub then delivers per message is printed."""
    rig = ardusub_rigs(serial=57600, scripts=True, params={"DH_OUT_MODE": 2, "DH_TLM_TRIM": 0})
    g = rig.gcs
    # On the line this test fills on purpose ArduSub drops what does not fit, a PARAM_VALUE
    # too (three PARAM_SETs went unanswered once in CI): the ground station retries, as
    # QGroundControl does.
    # The line is measured from the start, engaged or not: the text can come before ENGAGED
    # (once 6 vehicle seconds before it, after PARAM_SETs that went unanswered).
    start = g.t
    rig.engage(tries=10)
    _, _, said = g.text("fills", since=start, limit_s=120)
    g.run_until(g.t + 20)
    delivered = line_traffic(rig, g.t)["autopilot"]
    top = sorted(delivered[1].items(), key=lambda kv: -kv[1])[:6]
    print(f"\nthe daemon said: {said!r}; ArduSub sent {delivered[0]:.0f} B/s per vehicle "
          f"second; per message: " + ", ".join(f"{k} {v:.1f} Hz" for k, v in top))
    full = [t for _, c, t in g.texts if c == DAEMON and "fills" in t]
    assert len(full) == 1, full
    log = (rig.dir / "daemon.stderr").read_text(errors="replace")
    assert "set DH_TLM_TRIM 1" in log, log[-3000:]
    assert delivered[0] > 0.85 * 5760
