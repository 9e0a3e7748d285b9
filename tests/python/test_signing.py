"""MAVLink 2 signing everywhere on the bundled SITL (x10): the ground station gives the SITL
the key over SETUP_SIGNING (as to ArduSub), after which the SITL signs all it sends; the daemon,
started with `--signing-key`, uses only signed telemetry (`DH_SIGN_TLM 0`, the default) and
signs everything it sends; a ground station with the key tunes it; one without the key, and a
replay of a captured signed PARAM_SET, change nothing and are reported. The daemon is behind a router (`relay.py`), so that a replay can also reach it
without passing the SITL's own check."""

import hashlib
import os
import socket
import subprocess
import time

from pymavlink import mavutil

from conftest import daemon_binary, free_port, saved_params
from helpers import DAEMON, Gcs

PASSPHRASE = "depthhold signing test"


def key_file(directory):
    path = directory / "signing.key"
    path.write_text(PASSPHRASE + "\n")
    os.chmod(path, 0o600)
    return path


def test_a_keyed_ground_station_tunes_the_daemon_and_nobody_else_does(rigs, tmp_path):
    key_path = key_file(tmp_path)
    rig = rigs(depth=5.0, params={"DH_DEPTH": 5.0}, signing_key=key_path, router=True)
    g = rig.gcs
    # MAVProxy's `signing setup PASSPHRASE` key, to the SITL and to us.
    g.setup_signing(hashlib.sha256(PASSPHRASE.encode()).digest())
    # The daemon's frames are signed with the key (pymavlink now drops unsigned ones).
    g.recv("HEARTBEAT", lambda m: m.get_srcComponent() == DAEMON and m.get_signed())
    t0 = rig.engage()
    g.run_until(t0 + 20)

    # The keyed ground station tunes it.
    assert g.set_param("DH_K1", 0.5) == 0.5
    g.wait("DH_K1 saved", lambda: saved_params(rig.params_path).get("DH_K1") == "0.5")

    # An unsigned PARAM_SET from the same system id changes nothing, and is reported.
    plain = Gcs(rig.port, speedup=rig.speedup)
    try:
        t = g.t
        plain.conn.mav.param_set_send(1, DAEMON, b"DH_DEPTH", 9.0,
                                      mavutil.mavlink.MAV_PARAM_TYPE_REAL32)
        _, _, text = g.text("not signed", since=t - 1)
        print(f"\nthe daemon said: {text}")
    finally:
        plain.close()
    assert g.read_param("DH_DEPTH") == 5.0, "an unsigned PARAM_SET got in"

    # A signed PARAM_SET captured on the way (DH_DEPTH 6), replayed after a newer one (7).
    mav = g.conn.mav
    captured = mav.param_set_encode(1, DAEMON, b"DH_DEPTH", 6.0,
                                    mavutil.mavlink.MAV_PARAM_TYPE_REAL32).pack(mav)
    g.conn.write(captured)
    g.recv("PARAM_VALUE", lambda m: m.param_id == "DH_DEPTH" and m.param_value == 6.0)
    assert g.set_param("DH_DEPTH", 7.0) == 7.0
    t = g.t
    # Through the vehicle (the SITL drops the replay itself, as ArduSub does), and from
    # behind the router on the daemon's link (the daemon drops it and says so).
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        for _ in range(3):
            g.conn.write(captured)
            s.sendto(captured, rig.relay.inject)
            time.sleep(0.05)
    _, _, text = g.text("replayed", since=t - 1)
    print(f"the daemon said: {text}")
    g.run_until(g.t + 5)
    assert g.read_param("DH_DEPTH") == 7.0, "the replay set DH_DEPTH back"
    assert rig.daemon.poll() is None
    assert g.read_param("DH_STATE") == 1, "still ENGAGED"

    # Its timestamps never go back across a restart, even when the computer's clock does:
    # as if the clock had been an hour fast when the daemon last ran.
    assert rig.stop_daemon() == 0
    stamp_file = rig.log_dir / "signing-timestamp"
    saved = int(stamp_file.read_text())
    now = int((time.time() - 1420070400) * 100_000)
    assert abs(saved - now) < 60 * 100_000, f"saved {saved}, clock {now}"
    ahead = now + 3600 * 100_000
    stamp_file.write_text(f"{ahead}\n")
    rig.start_daemon()
    g.recv("HEARTBEAT", lambda m: m.get_srcComponent() == DAEMON and m.get_signed())
    used = max(ts for (_, sysid, compid), ts in g.conn.mav.signing.stream_timestamps.items()
               if (sysid, compid) == (1, DAEMON))
    assert used > ahead, f"signed with {used} after a saved {ahead}"


def test_a_key_others_may_read_is_refused_and_tcp_is_signed_too(tmp_path):
    key_path = key_file(tmp_path)
    os.chmod(key_path, 0o644)
    done = subprocess.run(
        [daemon_binary(), "run", "--connect", "udpout:127.0.0.1:9", "--params",
         tmp_path / "dh.parm", "--log", tmp_path / "logs", "--signing-key", key_path],
        capture_output=True, text=True, timeout=30)
    assert done.returncode != 0
    assert "chmod 600" in done.stderr, done.stderr
    assert PASSPHRASE not in done.stderr + done.stdout, "the key never reaches the log"
    # A TCP link signs like UDP: a client with the key hears the daemon's signed HEARTBEAT.
    port = free_port()
    daemon = subprocess.Popen(
        [daemon_binary(), "run", "--connect", f"tcpin:127.0.0.1:{port}", "--params",
         tmp_path / "dh.parm", "--log", tmp_path / "logs", "--signing-key", key_file(tmp_path)],
        stdout=subprocess.DEVNULL, stderr=open(tmp_path / "daemon.stderr", "wb"))
    try:
        end = time.monotonic() + 30
        while True:
            try:
                conn = mavutil.mavlink_connection(f"tcp:127.0.0.1:{port}", source_system=255,
                                                  source_component=190)
                break
            except OSError:
                assert time.monotonic() < end, "the daemon's tcpin never listened"
                time.sleep(0.2)
        try:
            conn.setup_signing(hashlib.sha256(PASSPHRASE.encode()).digest(), sign_outgoing=True)
            hb = None
            end = time.monotonic() + 30
            while hb is None and time.monotonic() < end:
                m = conn.recv_match(type="HEARTBEAT", blocking=True, timeout=1)
                if m is not None and m.get_srcComponent() == DAEMON:
                    hb = m
            assert hb is not None, "no HEARTBEAT from the daemon over TCP"
            assert hb.get_signed(), "the daemon's HEARTBEAT over TCP is signed"
        finally:
            conn.close()
    finally:
        daemon.terminate()
        daemon.wait(timeout=10)
