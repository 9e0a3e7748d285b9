"""MAVLink 2 signing beside the real ArduSub: ArduSub is given the key over SETUP_SIGNING (as
MAVProxy's `signing setup` does) and signs its telemetry; the daemon, started with the same
key, uses only signed telemetry (`DH_SIGN_TLM 0`, the default) and signs its fin commands,
which ArduSub obeys: the hold is as good as unsigned. The keyed ground station tunes the daemon
through ArduSub. From behind the router on the daemon's link (a second program there), an
unsigned PARAM_SET and a replayed signed one change nothing and are reported. Skipped, with
the reason, without an ArduSub SITL."""

import hashlib
import os
import socket

from ardusub import request_servo_outputs
from helpers import DAEMON, M, rms

PASSPHRASE = "depthhold beside ArduSub"


def test_ardusub_signed_link_holds_and_only_signed_fresh_changes_count(ardusub_rigs, tmp_path):
    key_path = tmp_path / "signing.key"
    key_path.write_text(PASSPHRASE + "\n")
    os.chmod(key_path, 0o600)
    key = hashlib.sha256(PASSPHRASE.encode()).digest()
    rig = ardusub_rigs(relay=True, signing_key=(key_path, key))
    g = rig.gcs
    hb = g.recv("HEARTBEAT", lambda m: m.get_srcComponent() == DAEMON)
    assert hb.get_signed(), "the daemon's HEARTBEAT, through ArduSub, is signed"
    t0 = rig.engage()
    g.run_until(t0 + 90)
    zero = rig.zero(t0 + 45, t0 + 90)
    truth = rig.hold_errors(t0 + 45, t0 + 90, zero)
    print(f"\nsigned link, hold 5 m, 45-90 s: truth RMS {100 * rms(truth):.2f} cm "
          f"over {len(truth)} samples")
    assert len(truth) > 500
    assert rms(truth) <= 0.01

    # The keyed ground station tunes the daemon through ArduSub.
    assert g.set_param("DH_K1", 0.5) == 0.5

    # Behind the router: an unsigned PARAM_SET as the ground station.
    plain = M.MAVLink(None, srcSystem=255, srcComponent=190)
    unsigned = plain.param_set_encode(1, DAEMON, b"DH_DEPTH", 9.0,
                                      M.MAV_PARAM_TYPE_REAL32).pack(plain)
    # A signed one captured from the ground station's own link, replayed after a newer one.
    mav = g.conn.mav
    captured = mav.param_set_encode(1, DAEMON, b"DH_DEPTH", 6.0,
                                    M.MAV_PARAM_TYPE_REAL32).pack(mav)
    g.conn.write(captured)
    g.recv("PARAM_VALUE", lambda m: m.param_id == "DH_DEPTH" and m.param_value == 6.0)
    assert g.set_param("DH_DEPTH", 5.0) == 5.0
    t = g.t
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        for _ in range(3):
            s.sendto(unsigned, rig.relay.inject)
            s.sendto(captured, rig.relay.inject)
    _, _, text = g.text("not signed", since=t - 1)
    print(f"the daemon said: {text}")
    _, _, text = g.text("replayed", since=t - 1)
    print(f"the daemon said: {text}")
    g.run_until(g.t + 10)
    assert g.read_param("DH_DEPTH") == 5.0, "an unsigned or replayed PARAM_SET got in"
    assert g.read_param("DH_STATE") == 1, "still ENGAGED"


def test_ardusub_obeys_only_signed_fin_commands(ardusub_rigs):
    """The control: the same signed ArduSub beside a daemon that has no key. ArduSub drops
    every unsigned frame on the daemon's link — its HEARTBEAT never reaches the ground
    station, its commands (stream requests, parameter reads) go unanswered, the stern output
    is never driven — which is why the hold above shows the daemon's signatures accepted."""
    key = hashlib.sha256(PASSPHRASE.encode()).digest()
    rig = ardusub_rigs(signing_key=(None, key), daemon=False)
    g = rig.gcs
    rig.start_daemon(wait=False)
    servos = request_servo_outputs(g)
    rig.arm()
    g.conn.mav.param_set_send(1, DAEMON, b"DH_ENABLE", 1, M.MAV_PARAM_TYPE_INT32)
    t0 = g.t
    g.run_until(t0 + 20)
    assert g.daemon_heartbeats == 0, "an unsigned HEARTBEAT got through ArduSub"
    stern = {r[1] for r in servos if r[0] > t0}
    print(f"\nunsigned daemon beside a signed ArduSub: no HEARTBEAT through it, "
          f"SERVO_OUTPUT_RAW servo9 {sorted(stern)}")
    # 0: the output was never driven; 1500: trim.
    assert stern and stern <= {0, 1500}, f"ArduSub obeyed unsigned fin commands: {sorted(stern)}"
    assert rig.procs["daemon"].poll() is None
    # It heard ArduSub (signed frames decode without a key), but its commands went unanswered.
    log = (rig.dir / "daemon.stderr").read_text(errors="replace")
    assert "autopilot 1/1 adopted" in log and "unanswered" in log, log[-2000:]
