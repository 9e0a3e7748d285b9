"""Bring your own vehicle, over MAVLink as a user with MAVProxy does it (README, "Bring your
own vehicle: `DH_IDENT` and `depthhold identify`"; the Rust model is
sitl/tests/daemon_identify.rs): the bundled SITL flies the NPS AUV II
(`sitl/scenarios/nps-auv2-sine.toml`'s plant and sensors, ×10, seed 3), the daemon starts from
REMUS's pitch and yaw model (the wrong vehicle), is engaged by PARAM_SET, flies the manoeuvre on
PARAM_SET DH_IDENT 1, `depthhold identify` fits its tick CSV into a .parm, every value of which
is then PARAM_SET into the running daemon (as `param load` does, between DH_ENABLE 0 and 1), and
the identified model flies 10 + 5 sin(0.1 t) engaged, without a failsafe, within 1.5× of the
RMS of a fresh daemon on the hand-entered true model (params/nps-auv2.parm) flown the same way
on a fresh SITL. Every duration is vehicle time."""

import math
import os
import re
import struct
import subprocess
import time
from pathlib import Path

import pytest

from conftest import REPO, Rig, _wait_ready, free_udp_port, param_table, spawn
from helpers import DAEMON, LIMIT_S, Gcs, rms

SCENARIO = REPO / "sitl" / "scenarios" / "nps-auv2-sine.toml"
NPS_PARM = REPO / "params" / "nps-auv2.parm"
SPEEDUP = 10
SEED = 3
# The SITL's surface pressure (hPa), given to a daemon that starts under water (the Rust
# rigs' SURFACE_HPA).
SURFACE_HPA = 1013.25
# The restoring moment z_g W of the NPS AUV II (sitl/models/nps-auv2.toml): 0.061 m x 53 400 N.
RESTORING_NM = 3257.4
MQ_TRUE = 50022.0
FS_TRUE = -3128.0


def binaries_or_skip():
    """(daemon, SITL) binaries; the test is skipped, saying which is missing, without them."""
    target = REPO / os.environ.get("CARGO_TARGET_DIR", "target")
    found = []
    for env, name in (("DEPTHHOLD_BIN", "depthhold"), ("DEPTHHOLD_SITL_BIN", "depthhold-sitl")):
        path = Path(os.environ[env]) if os.environ.get(env) else target / "release" / name
        if not path.is_file():
            pytest.skip(f"no {name} binary at {path} (set {env} to a built one)")
        found.append(path)
    return found


def parm_file(path: Path):
    """NAME -> float of a .parm file, in file order (comments and blank lines skipped)."""
    out = {}
    for line in path.read_text().splitlines():
        line = line.split("#", 1)[0].strip()
        if line:
            name, value = line.split()[:2]
            out[name] = float(value)
    return out


def f32(value):
    """`value` as the float32 a PARAM_SET carries."""
    return struct.unpack("<f", struct.pack("<f", value))[0]


def wrong_vehicle():
    """params/nps-auv2.parm with its pitch and yaw model replaced by REMUS's (the daemon's
    defaults), its robust gain REMUS's (the file's is set by its own plane's moment), and the
    gains that scale with m_q scaled by REMUS's m_q over the NPS AUV II's: the same tuning for
    the wrong vehicle (`wrong_vehicle()` of the Rust test)."""
    remus = {name: default for _, name, default in param_table()}
    ratio = f32(remus["DH_MQ"]) / MQ_TRUE
    out = parm_file(NPS_PARM)
    for name in out:
        if (name in ("DH_MQ", "DH_FS", "DH_BR", "DH_NRR", "DH_CQ")
                or name.startswith("DH_TH0_")):
            out[name] = remus[name]
        elif name in ("DH_K3", "DH_GAMMA", "DH_TH_RADIUS"):
            out[name] *= ratio
    return out


class ScenarioRig(Rig):
    """A conftest `Rig` whose SITL serves a scenario file of its own."""

    def __init__(self, directory, sitl_bin, scenario, **kwargs):
        super().__init__(directory, **kwargs)
        self.sitl_bin = sitl_bin
        self.scenario = scenario

    def start(self):
        port = free_udp_port()
        log = self.dir / "sitl.stderr"
        self.sitl = spawn(
            [self.sitl_bin, "serve", "--listen", f"127.0.0.1:{port}", "--speedup", self.speedup,
             "--seed", self.seed, "--status-every", "0", "--scenario", self.scenario],
            log, stdout=subprocess.PIPE,
        )
        self.port = port
        _wait_ready(self.sitl, port, log)
        self.gcs = Gcs(port, speedup=self.speedup)
        self.start_daemon()
        return self

    def csv(self):
        """The daemon's tick CSV."""
        found = sorted(p for p in self.log_dir.glob("depthhold-*.csv") if "latency" not in p.name)
        assert found, f"no tick CSV in {self.log_dir}: {sorted(self.log_dir.iterdir())}"
        assert len(found) == 1, f"more than one tick CSV: {found}"
        return found[0]


def nps_rig(directory, sitl_bin, params):
    """A rig of the NPS AUV II scenario whose daemon starts with `params`, holding 10 m."""
    params = dict(params, DH_DEPTH=10.0, DH_SURF_PRESS=SURFACE_HPA)
    return ScenarioRig(directory, sitl_bin, SCENARIO, params=params, seed=SEED, speedup=SPEEDUP)


def csv_rows(path: Path):
    """The tick CSV as dicts of its columns (text)."""
    lines = path.read_text().splitlines()
    head = lines[0].split(",")
    return [dict(zip(head, line.split(","))) for line in lines[1:]
            if line.count(",") + 1 == len(head)]


def daemon_texts(g, since=0.0):
    return [(t, text) for t, comp, text in g.texts if comp == DAEMON and t >= since]


def fly_manoeuvre(rig):
    """PARAM_SET DH_IDENT 1 on `rig`'s engaged daemon and wait until the manoeuvre is done
    (not refused, not aborted, DH_IDENT back to 0); returns the vehicle time it ended at."""
    g = rig.gcs
    since = g.t
    assert g.set_param("DH_IDENT", 1) == 1
    g.wait("the manoeuvre's start (or its refusal)", lambda: any(
        "identification: stern" in x or "identification refused" in x
        for _, x in daemon_texts(g, since)))
    refused = [x for _, x in daemon_texts(g, since) if "identification refused" in x]
    assert not refused, " | ".join(x for _, x in daemon_texts(g, since))
    t_ident, _, _ = g.text("identification: stern", since=since)
    limit = 200.0 / rig.speedup * 3 + LIMIT_S

    def ended():
        return any("identification done" in x or "identification aborted" in x
                   for _, x in daemon_texts(g, t_ident))

    g.wait("the manoeuvre's end", ended, limit_s=limit)
    said = " | ".join(x for _, x in daemon_texts(g, since))
    assert not any("identification aborted" in x for _, x in daemon_texts(g, t_ident)), said
    t_done = next(t for t, x in daemon_texts(g, t_ident) if "identification done" in x)
    print(f"manoeuvre: DH_IDENT 1 at {since:.1f} s, done at {t_done:.1f} s "
          f"({t_done - t_ident:.0f} s): {said}")
    assert g.read_param("DH_IDENT") == 0, "the daemon sets DH_IDENT back to 0"
    return t_done


def fit_log(rig, daemon_bin, t_done, directory, options):
    """`depthhold identify` on `rig`'s tick CSV once it holds vehicle time `t_done`, with
    `options` and the parameters flown (`--params`); checks that it succeeds and prints m_q
    and F_s with their intervals; returns NAME -> value of the .parm it wrote."""
    g = rig.gcs
    csv = rig.csv()
    end = time.monotonic() + LIMIT_S
    while True:
        rows = csv_rows(csv)
        if rows and float(rows[-1]["t"]) >= t_done:
            break
        assert time.monotonic() < end, f"the CSV ends at {rows[-1]['t'] if rows else None}"
        g.run_until(g.t + 0.2)
    phases = sorted({r["ident"] for r in rows if r["ident"] not in ("", "0")})
    flown = directory / "flown.parm"
    flown.write_text(rig.params_path.read_text())
    vehicle = directory / "vehicle.parm"
    t_fit = time.monotonic()
    fit = subprocess.run(
        [daemon_bin, "identify", csv, *options, "--params", flown, "--out", vehicle],
        capture_output=True, text=True, timeout=300,
    )
    fit_s = time.monotonic() - t_fit
    print(f"depthhold identify ({len(rows)} rows, t {rows[0]['t']}..{rows[-1]['t']} s, vehicle "
          f"{g.t:.1f} s, ident phases {phases}, {fit_s:.1f} s):\n{fit.stdout}{fit.stderr}")
    assert fit.returncode == 0, fit.stderr
    for name in ("DH_MQ", "DH_FS"):
        assert re.search(rf"^\s*{name}\s+\S+\s+±\s+\S+", fit.stdout, re.M), \
            f"{name} with its interval: {fit.stdout}"
    return parm_file(vehicle)


def fly_sine(rig, since):
    """Fly 10 + 5 sin(0.1 t) engaged on `rig` (60 s on it, then two periods scored), stop its
    daemon and check that no failsafe the model can cause came after vehicle time `since`;
    returns (RMS of x1 in m, a line that describes the flight)."""
    g = rig.gcs
    assert g.set_param("DH_TRAJ_AMP", 5) == 5
    assert g.set_param("DH_TRAJ_OMG", 0.1) == pytest.approx(0.1)
    t_sine = g.t
    assert g.set_param("DH_TRAJ", 1) == 1
    g.run_until(t_sine + 60)
    t_from = g.t
    g.run_until(t_from + 126)
    t_to = g.t
    assert rig.stop_daemon() == 0, rig.daemon_log()
    failsafes = [(t, x) for t, x in daemon_texts(g, since) if "FAILSAFE" in x]
    # What the model can cause (tracking, pitch, the fin check) must not happen; a
    # telemetry stall of the machine at x10 (once in nine runs, 340 s in) is reported.
    stale = [f for f in failsafes if "telemetry older" in f[1]]
    if stale:
        print(f"telemetry stall (the machine): {stale}")
    assert not [f for f in failsafes if f not in stale], f"FAILSAFE: {failsafes}"
    late = [r for r in csv_rows(rig.csv())
            if t_from <= float(r["t"]) <= t_to and r["state"] == "ENGAGED"]
    assert len(late) > 5000, f"{len(late)} ENGAGED ticks in {t_to - t_from:.0f} s"
    x1 = [float(r["x1"]) for r in late]
    score = rms(x1)
    direct = rms(float(r["z"]) - float(r["z_d"]) for r in late)
    fin_max = parm_file(rig.params_path)["DH_FIN_MAX"]  # the daemon saves every parameter
    saturated = sum(abs(float(r["stern_deg"])) > fin_max - 0.5 for r in late) / len(late)
    thrust = [float(r["thrust_n"]) for r in late]
    slowest = min(float(r["u"]) for r in late)
    return score, (
        f"from {t_from - t_sine:.0f} s to {t_to - t_sine:.0f} s on it ({len(late)} ticks): RMS "
        f"x1 {100 * score:.2f} cm (z - z_d {100 * direct:.2f} cm), largest "
        f"{100 * max(map(abs, x1)):.2f} cm; stern at its {fin_max:.0f} deg limit "
        f"{saturated:.0%} of the ticks, thrust mean {sum(thrust) / len(thrust):.0f} N, "
        f"slowest {slowest:.2f} m/s")


def test_the_identification_sequence_over_mavlink_flies_fits_and_loads(tmp_path):
    daemon_bin, sitl_bin = binaries_or_skip()
    wall0 = time.monotonic()
    start = wrong_vehicle()
    rig = nps_rig(tmp_path / "rig", sitl_bin, start)
    try:
        rig.start()
        g = rig.gcs
        g.beat_in_background()  # also while `depthhold identify` runs
        print(f"\nwrong vehicle: DH_MQ {start['DH_MQ']}, DH_FS {start['DH_FS']}, DH_K3 "
              f"{start['DH_K3']:.4g}, DH_CQ {start['DH_CQ']:.4g}, DH_GAMMA "
              f"{start['DH_GAMMA']:.4g}, DH_TH_RADIUS {start['DH_TH_RADIUS']:.4g}")

        # 1-2. Engaged on the wrong model, 30 s, then the manoeuvre.
        t_engaged = rig.engage()
        g.run_until(t_engaged + 30)
        t_done = fly_manoeuvre(rig)

        # 3. Fit the tick CSV, the gains scaled from the parameters flown.
        assert parm_file(rig.params_path)["DH_MQ"] == pytest.approx(start["DH_MQ"], rel=1e-6)
        got = fit_log(rig, daemon_bin, t_done, tmp_path, ["--restoring", str(RESTORING_NM)])
        mq, fs = got["DH_MQ"], got["DH_FS"]
        print(f"identified: m_q {mq:.0f} kg m^2 (true {MQ_TRUE:.0f}, {mq / MQ_TRUE - 1:+.0%}), "
              f"F_s {fs:.0f} kg/rad (true {FS_TRUE:.0f}, {fs / FS_TRUE - 1:+.0%}); "
              f"{len(got)} parameters written")
        # m_q only scales the gains; the law flies on F_s / m_q.
        assert abs(mq / MQ_TRUE - 1) < 0.4, f"m_q {mq}"
        assert fs < 0 and abs((fs / mq) / (FS_TRUE / MQ_TRUE) - 1) < 0.2, f"F_s {fs}, m_q {mq}"

        # 4. Loaded as `param load` would, DH_ENABLE 0 around it; ENGAGED again, 90 s.
        assert g.set_param("DH_ENABLE", 0) == 0
        for name, value in got.items():
            echoed = g.set_param(name, value)
            assert echoed == f32(value), f"{name}: sent {value}, echoed {echoed}"
        t_load = g.t
        g.run_until(t_load + 1)  # as the Rust test's settle(): 1 s disengaged after the load
        assert g.set_param("DH_ENABLE", 1) == 1
        t_again, _, text = g.text("ENGAGED", since=t_load)
        print(f"loaded {len(got)} parameters; at {t_again:.1f} s: {text}")
        g.run_until(t_again + 90)

        at = next(r for r in csv_rows(rig.csv()) if float(r["t"]) >= t_again)
        print(f"re-engaged at {float(at['t']):.1f} s at depth {float(at['z']):.2f} m, pitch "
              f"{float(at['pitch_deg']):.1f} deg, u {float(at['u']):.2f} m/s")
        score, flown_line = fly_sine(rig, t_load)
        print(f"10 + 5 sin(0.1 t), identified model: {flown_line}")
    finally:
        rig.close()

    # 5. The hand-entered true model, a fresh daemon on a fresh SITL, flown the same way.
    rig = nps_rig(tmp_path / "true", sitl_bin, parm_file(NPS_PARM))
    try:
        rig.start()
        rig.gcs.beat_in_background()
        t_engaged = rig.engage()
        rig.gcs.run_until(t_engaged + 30)
        true_score, true_line = fly_sine(rig, t_engaged)
        print(f"10 + 5 sin(0.1 t), hand-entered model: {true_line}; test wall time "
              f"{time.monotonic() - wall0:.0f} s")
    finally:
        rig.close()
    assert math.isfinite(score) and score < 1.5 * true_score, \
        f"identified {100 * score:.2f} cm, hand-entered {100 * true_score:.2f} cm"


# REMUS 100 (sitl/models/remus100.toml): z_g W = 0.0196 m x 299 N, Prestero's m_q = I_y - M_qdot
# and M_uu_delta_s; through the heave coupling the pitch sees 8.27 and -5.87.
REMUS_RESTORING_NM = 0.0196 * 299.0
REMUS_MQ, REMUS_FS = 8.33, -6.15
# The sensors a real ArduSub SITL shows its companion (`serve`'s default without a scenario,
# `SensorConfig::ardusub`; README "Beside a real ArduSub"), for a SITL that starts under water.
REMUS_AT_10_M = """duration_s = 3600.0
[plant]
initial = { depth_m = 10.0, u_mps = 1.54 }
[sensors]
depth_noise_m = 0.0115
attitude_noise_deg = 0.01
gyro_noise_dps = 0.004
dvl_noise_mps = 0.0023
"""


def test_on_remus_the_sequence_over_mavlink_gives_prestero_m_q_and_f_s_within_ten_percent(
        tmp_path):
    """REMUS itself, the daemon on its defaults (REMUS's model, DH_IDENT_S 60), at x3: the
    manoeuvre over MAVLink, `depthhold identify --restoring 5.86 --fin-rate 60`, Prestero's
    m_q and F_s within 10 %, and every value of the .parm taken by PARAM_SET. The machine's
    timing shapes the fit: a loaded machine's stall puts a command up to 0.3 s of vehicle
    time from its tick at x10 (README); here at x4 four runs gave m_q 8.00-8.80 and F_s
    -5.78..-5.96, at x3 8.08-8.28 and -5.79..-5.89 (with 45 s phases 7.90-7.97 and
    -5.69..-5.74: closer together, further from Prestero's)."""
    daemon_bin, sitl_bin = binaries_or_skip()
    scenario = tmp_path / "remus.toml"
    scenario.write_text(REMUS_AT_10_M)
    rig = ScenarioRig(tmp_path / "rig", sitl_bin, scenario, seed=5, speedup=3,
                      params={"DH_SURF_PRESS": SURFACE_HPA})
    try:
        rig.start()
        g = rig.gcs
        g.beat_in_background()
        t_engaged = rig.engage()
        g.run_until(t_engaged + 30)
        t_done = fly_manoeuvre(rig)
        got = fit_log(rig, daemon_bin, t_done, tmp_path,
                      ["--restoring", str(REMUS_RESTORING_NM), "--fin-rate", "60"])
        mq, fs = got["DH_MQ"], got["DH_FS"]
        print(f"identified: m_q {mq:.3f} kg m^2 (Prestero {REMUS_MQ}, {mq / REMUS_MQ - 1:+.1%}), "
              f"F_s {fs:.3f} kg/rad ({REMUS_FS}, {fs / REMUS_FS - 1:+.1%})")
        assert abs(mq / REMUS_MQ - 1) < 0.1, f"m_q {mq}"
        assert abs(fs / REMUS_FS - 1) < 0.1, f"F_s {fs}"
        assert g.set_param("DH_ENABLE", 0) == 0
        for name, value in got.items():
            echoed = g.set_param(name, value)
            assert echoed == f32(value), f"{name}: sent {value}, echoed {echoed}"
    finally:
        rig.close()
