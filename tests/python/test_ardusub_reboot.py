"""The autopilot reboots mid-dive: MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN (forced) to the real
ArduSub holding 10 m, the physics keeping the vehicle where it is (json-physics
--keep-on-restart). ArduSub boots underwater and zeroes its depth sensor at 10 m; the daemon
goes IDLE, adopts it again, keeps its own zero (says so) and does not follow ArduSub's moved
zero; the fins stay at trim until the operator arms again, and the hold then resumes at the
true 10 m. Every duration is vehicle time. Skipped, with the reason, without an ArduSub SITL."""

import math
import statistics
import subprocess

from conftest import daemon_binary
from helpers import M, rms

FORCE = 20190226  # ArduPilot's "reboot even when armed"


def test_ardusub_reboots_at_depth_and_the_daemon_keeps_its_zero(ardusub_rigs):
    rig = ardusub_rigs(params={"DH_DEPTH": 10.0, "DH_OUT_MODE": 2}, scripts=True,
                       keep_on_restart=True)
    g = rig.gcs
    t0 = rig.engage()
    g.run_until(t0 + 60)
    before = rig.physics.truth()["depth"]
    assert abs(before - 10.0) < 0.1, before
    t_reboot = g.t
    g.conn.mav.command_long_send(1, 1, M.MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN, 0,
                                 1, 0, 0, 0, 0, FORCE, 0)
    t_kept, _, kept = g.text("zeroed its depth", since=t_reboot)
    t_idle, _, _ = g.text("IDLE", since=t_reboot)
    print(f"\nrebooted at {t_reboot:.1f} s; the daemon said at {t_kept:.1f} s: {kept!r}")
    # Disarmed after the reboot, the daemon IDLE: the fins at trim (or not driven) until armed.
    g.run_until(max(t_kept, t_idle) + 10)
    t_arm = g.t
    rig.arm()
    t_engaged, _, _ = g.text("ENGAGED", since=t_arm)
    rig.ticks(until=t_engaged + 1)  # the physics' log has flushed past it by now
    rows = rig.physics.rows()
    idle = {(r["pwm_s"], r["pwm_t"]) for r in rows if max(t_kept, t_idle) <= r["t"] <= t_arm}
    print(f"stern and propeller outputs while IDLE: {sorted(idle)}")
    assert idle and idle <= {(0.0, 0.0), (1500.0, 1500.0)}, idle
    # The hold resumes at 10 m, not 10 m under ArduSub's new zero (9.4 m deeper).
    g.run_until(t_engaged + 60)
    truth = [rig.physics.depth_at(t) - 10.0 for t in
             [t_engaged + 30 + 0.1 * k for k in range(300)]]
    truth = [x for x in truth if not math.isnan(x)]
    ours = [float(r["z"]) for r in rig.ticks(until=t_engaged + 60)
            if t_engaged + 30 <= float(r["t"]) <= t_engaged + 60 and r["state"] == "ENGAGED"]
    ardusub = statistics.median(d for t, d in g.truth if t_engaged + 30 <= t <= t_engaged + 60)
    print(f"after re-arming: true depth off 10 m by {100 * statistics.fmean(truth):+.1f} cm "
          f"(RMS {100 * rms(truth):.1f}); the daemon's depth {statistics.fmean(ours):.3f} m, "
          f"ArduSub's own (GLOBAL_POSITION_INT, EKF with GPS) {ardusub:.3f} m")
    assert len(truth) > 200 and len(ours) > 200
    # Followed, the moved zero would put the vehicle 9.4 m deeper. Measured: +20 cm, and
    # ArduSub's own depth agrees with the daemon's — ArduSub's simulated water-pressure
    # sensor reads about 20 hPa lower after its reboot at the same true depth.
    assert abs(statistics.fmean(truth)) < 0.5
    assert rms([z - 10.0 for z in ours]) < 0.03, "the hold itself"
    assert abs(statistics.fmean(ours) - ardusub) < 0.1, "one depth for both again"

    # What the operator opens afterwards: `depthhold plot` of this run's log.
    log = sorted(p for p in rig.log_dir.glob("*.csv") if "latency" not in p.name)[-1]
    done = subprocess.run([daemon_binary(), "plot", log], capture_output=True, text=True,
                          timeout=120)
    print(done.stdout)
    assert done.returncode == 0, done.stderr
    # The log's phases: the hold, the daemon idle while the autopilot boots and is disarmed,
    # the hold again. (A FAILSAFE row appears only if a tick closes between the telemetry going
    # stale and the autopilot's disarmed heartbeat: timing, not behaviour; the STATUSTEXTs above
    # are the behaviour.)
    phases = [w[4] for w in (line.split() for line in done.stdout.splitlines())
              if len(w) > 4 and w[0][0].isdigit() and w[1] == "–"]
    assert phases.count("ENGAGED") >= 2 and "IDLE" in phases[phases.index("ENGAGED"):], \
        done.stdout
    png = log.with_suffix(".png")
    assert png.stat().st_size > 50_000
