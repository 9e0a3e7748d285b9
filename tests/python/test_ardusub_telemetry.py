"""Does the bundled SITL predict ArduSub? The same probe, on a real ArduSub SITL and on
`depthhold-sitl serve` with its defaults, both at rest afloat at speed-up 4 with no daemon:
the rates ATTITUDE and SCALED_PRESSURE2 are delivered at when asked for 50 Hz (vehicle time)
and their jitter, the noise and quantisation of the water pressure, the noise of the pitch,
and how long a MAV_CMD_DO_SET_SERVO takes at least to show in SERVO_OUTPUT_RAW. The figures are
printed side by side (the README's table) and must agree within the bounds below."""

import math
import statistics

from conftest import start_sitl, stop
from helpers import Gcs, M

SECONDS = 20.0
SPEEDUP = 4
SPEC_GRAV = 1.024  # the ArduSub SITL's water (BARO_SPEC_GRAV of the launcher)


def probe(g, spec_grav):
    """The figures of one vehicle (vehicle time; `g` a helpers.Gcs on it)."""
    att, press, servo, velocity = [], [], [], []

    def hook(m):
        if m.get_srcComponent() != 1:
            return
        kind = m.get_type()
        if kind == "ATTITUDE":
            att.append((m.time_boot_ms / 1000.0, m.pitch, m.pitchspeed))
        elif kind == "SCALED_PRESSURE2":
            press.append((m.time_boot_ms / 1000.0, m.press_abs))
        elif kind == "SERVO_OUTPUT_RAW":
            servo.append((m.time_usec / 1e6, m.servo9_raw))
        elif kind == "LOCAL_POSITION_NED":
            velocity.append((m.time_boot_ms / 1000.0, m.vz))

    g.hooks.append(hook)
    for msg_id in (M.MAVLINK_MSG_ID_ATTITUDE, M.MAVLINK_MSG_ID_SCALED_PRESSURE2,
                   M.MAVLINK_MSG_ID_SERVO_OUTPUT_RAW, M.MAVLINK_MSG_ID_LOCAL_POSITION_NED):
        g.set_interval(msg_id, 50)
    # The new rates in force, and ArduSub's EKF with an origin (its LOCAL_POSITION_NED
    # starts with it, about 20 s after boot).
    g.run_until(max(g.t + 2, 30.0))
    del att[:], press[:], velocity[:]
    g.run_until(g.t + SECONDS)

    def rate_and_jitter(samples):
        times = [x[0] for x in samples]
        gaps = [b - a for a, b in zip(times, times[1:])]
        return (len(times) - 1) / (times[-1] - times[0]), 1000 * statistics.pstdev(gaps)

    pressures = [p for _, p in press]
    steps = [abs(b - a) for a, b in zip(pressures, pressures[1:]) if b != a]
    mean = statistics.fmean(pressures)
    dev = [p - mean for p in pressures]
    # How much of one sample's noise is still in the next (1: a held value, 0: white).
    correlation = sum(a * b for a, b in zip(dev, dev[1:])) / sum(d * d for d in dev)
    # Measured from the newest vehicle time the probe has seen when it sends: a probe that
    # reads late (a loaded machine, × the speed-up) sees an older time and adds its own delay,
    # so the vehicle's latency is the least of several tries (the median of six read
    # 21.6 ms on ArduSub on a quiet machine and 50.1 ms on a loaded one).
    latencies = []
    for k in range(10):
        pwm = 1600 if k % 2 == 0 else 1400
        g.drain()
        sent = g.t
        g.command(M.MAV_CMD_DO_SET_SERVO, 9, pwm)
        g.wait(f"servo 9 at {pwm}", lambda: any(t > sent and v == pwm for t, v in servo))
        shown = next(t for t, v in servo if t > sent and v == pwm)
        latencies.append(shown - sent)
    g.command(M.MAV_CMD_DO_SET_SERVO, 9, 1500)
    return {
        "ATTITUDE rate (Hz)": rate_and_jitter(att)[0],
        "ATTITUDE jitter (ms)": rate_and_jitter(att)[1],
        "SCALED_PRESSURE2 rate (Hz)": rate_and_jitter(press)[0],
        "SCALED_PRESSURE2 jitter (ms)": rate_and_jitter(press)[1],
        "pressure noise (cm of water)": 100 * statistics.pstdev(pressures) * 100
        / (9800 * spec_grav),
        "pressure step (hPa)": min(steps) if steps else math.nan,
        "pressure noise, correlation with the next sample": correlation,
        "pitch noise (deg)": math.degrees(statistics.pstdev([x[1] for x in att])),
        "pitch-rate noise (deg/s)": math.degrees(statistics.pstdev([x[2] for x in att])),
        "DO_SET_SERVO to output (ms)": 1000 * min(latencies),
        "LOCAL_POSITION_NED rate (Hz)": rate_and_jitter(velocity)[0] if len(velocity) > 2
        else 0.0,
        "vertical-velocity noise (cm/s)": 100 * statistics.pstdev([v for _, v in velocity])
        if len(velocity) > 2 else math.nan,
    }


# name: (largest ratio between the two, or None to compare by difference), largest difference
BOUNDS = {
    "ATTITUDE rate (Hz)": (1.1, None),
    "SCALED_PRESSURE2 rate (Hz)": (1.1, None),
    "ATTITUDE jitter (ms)": (None, 5.0),
    "SCALED_PRESSURE2 jitter (ms)": (None, 5.0),
    "pressure noise (cm of water)": (1.3, None),
    "pressure noise, correlation with the next sample": (None, 0.1),
    "pitch noise (deg)": (None, 0.02),
    "pitch-rate noise (deg/s)": (None, 0.05),
    "LOCAL_POSITION_NED rate (Hz)": (1.1, None),
    "vertical-velocity noise (cm/s)": (1.5, None),
    "DO_SET_SERVO to output (ms)": (None, 30.0),
}


def test_ardusub_telemetry_is_what_the_bundled_sitl_sends(ardusub_rigs, tmp_path):
    ardusub = ardusub_rigs(speedup=SPEEDUP, daemon=False)
    real = probe(ardusub.gcs, SPEC_GRAV)
    process, port = start_sitl(tmp_path, speedup=SPEEDUP)
    ours = Gcs(port, speedup=SPEEDUP)
    try:
        grav = ours.read_param("BARO_SPEC_GRAV", component=1)
        bundled = probe(ours, grav)
    finally:
        ours.close()
        stop(process)
    print(f"\n| measured at rest, speed-up {SPEEDUP} | ArduSub SITL | depthhold-sitl serve |")
    print("|---|---:|---:|")
    for name in real:
        print(f"| {name} | {real[name]:.3g} | {bundled[name]:.3g} |")
    for name, (ratio, diff) in BOUNDS.items():
        a, b = real[name], bundled[name]
        if ratio is not None:
            assert max(a, b) / min(a, b) <= ratio, f"{name}: ArduSub {a:.3g}, ours {b:.3g}"
        else:
            assert abs(a - b) <= diff, f"{name}: ArduSub {a:.3g}, ours {b:.3g}"
