"""The security issue's two attacks, run against the daemon holding 7.5 m on the bundled SITL
(x5), one layer at a time and all together (README "Security"):

1. a flood from system 42 — an armed sub's HEARTBEAT, wild ATTITUDE and pressure,
   PARAM_SET DH_DEPTH 50, a set-point to 40 m and a command for the daemon, garbage;
2. SCALED_PRESSURE2 posing as the autopilot (1/1), 3 m shallower than the truth, 200 a second.

Each must leave the hold within 1 cm RMS (the SITL's truth) and DH_DEPTH at 7.5. The attacker
is a process of its own (`attacker.py`); the router between SITL and daemon, where one is
used, too (`relay.py`)."""

import hashlib
import math
import os
import subprocess
import sys
from pathlib import Path

from conftest import spawn, stop
from test_bad_input import udp_ports

HOLD = 7.5
ATTACK_S = 8.0
FLOOD_HZ = 20_000
# Through the vehicle, every frame of the flood is also routed to the ground station (as
# ArduSub does), whose pymavlink reader records the truth: a tenth of the rate keeps it alive.
FLOOD_VIA_VEHICLE_HZ = 2_000
PRESSURE_HZ = 200
RMS_MAX_M = 0.01
# The attacks are paced in wall time and share two cores with the SITL, the router and the
# ground station; every wall millisecond a starved process loses is SPEEDUP milliseconds of the
# vehicle's. At x10 a 50 ms stall of the router is a DH_FS_TIMEOUT of silence (seen once in CI:
# 1.36 cm against 0.24-0.28 cm in every other run); at x5 the same stall is 0.25 s.
SPEEDUP = 5
PASSPHRASE = "depthhold security test"


def start_attack(rig, port, kind, rate, name):
    return spawn([sys.executable, Path(__file__).parent / "attacker.py", port, kind, rate,
                  ATTACK_S, "--depth", HOLD], rig.dir / f"{name}.stderr",
                 stdout=subprocess.PIPE)


def finish(rig, attackers, attack_s=None):
    """Pump the ground station until every attacker (of `attack_s` wall seconds, ATTACK_S by
    default) is done; the datagrams each sent."""
    g = rig.gcs
    g.wait("the attack to end", lambda: all(a.poll() is not None for a in attackers),
           limit_s=(ATTACK_S if attack_s is None else attack_s) + 30)
    sent = []
    for a in attackers:
        out = a.stdout.read().decode().split()
        assert a.returncode == 0 and out, f"the attacker failed: {a.returncode} {out}"
        sent.append(int(out[0]))
        stop(a)
    return sent


def held(rig, params=None, router=False, signing=None):
    """A rig holding HOLD for 30 s; with `signing` (a directory), MAVLink 2 signing everywhere:
    the SITL gets the key over SETUP_SIGNING and the daemon reads it from a file."""
    values = {"DH_DEPTH": HOLD}
    values.update(params or {})
    key_path = None
    if signing is not None:
        key_path = signing / "signing.key"
        key_path.write_text(PASSPHRASE + "\n")
        os.chmod(key_path, 0o600)
    rig = rig(depth=HOLD, params=values, router=router, signing_key=key_path, speedup=SPEEDUP)
    if signing is not None:
        rig.gcs.setup_signing(hashlib.sha256(PASSPHRASE.encode()).digest())
    t0 = rig.engage()
    rig.gcs.run_until(t0 + 30)
    return rig


def rms(g, t0, t1):
    d = [x for _, x in g.depths(t0, t1)]
    assert len(d) > 100, f"{len(d)} truth samples between {t0:.0f} and {t1:.0f} s"
    return math.sqrt(sum((x - HOLD) ** 2 for x in d) / len(d))


def still_holding(rig, t_start, label, sent):
    g = rig.gcs
    t_end = g.t
    g.run_until(t_end + 5)
    assert rig.daemon.poll() is None, f"the daemon exited:\n{rig.daemon_log()}"
    assert g.read_param("DH_DEPTH") == HOLD, "DH_DEPTH changed"
    assert g.read_param("DH_STATE") == 1, "no longer ENGAGED"
    e = rms(g, t_start, t_end + 5)
    print(f"\n{label}: sent {sent} in {ATTACK_S:.0f} s wall ({t_end - t_start:.0f} s vehicle); "
          f"hold RMS {100 * e:.2f} cm")
    said = [line for line in rig.daemon_log().splitlines()
            if "FAILSAFE" in line or "ENGAGED" in line]
    assert e <= RMS_MAX_M, f"hold RMS {100 * e:.2f} cm under attack; the daemon said: {said[-6:]}"


def test_a_udpout_socket_hears_only_its_peer(rigs):
    """Layer 1, `udpout`: the socket is bound to the loopback and connected to the SITL."""
    rig = held(rigs)
    ports = udp_ports(rig.daemon.pid)
    assert [ip for ip, _ in ports] == ["127.0.0.1"], ports
    t0 = rig.gcs.t
    attackers = [start_attack(rig, ports[0][1], "flood", FLOOD_HZ, "flood"),
                 start_attack(rig, ports[0][1], "pressure", PRESSURE_HZ, "pressure")]
    still_holding(rig, t0, "udpout, both attacks at the daemon's port", finish(rig, attackers))


def test_udpin_listens_to_the_pinned_autopilot_only(rigs):
    """Layer 1, `udpin` behind a router: the router's address is pinned at the first
    autopilot HEARTBEAT; both attacks sent straight to the daemon's port are dropped and
    reported to the ground station."""
    rig = held(rigs, router=True)
    t0 = rig.gcs.t
    attackers = [start_attack(rig, rig.daemon_port, "flood", FLOOD_HZ, "flood"),
                 start_attack(rig, rig.daemon_port, "pressure", PRESSURE_HZ, "pressure")]
    sent = finish(rig, attackers)
    _, _, text = rig.gcs.text("udpin: dropped", since=t0)
    print(f"\nthe daemon said: {text}")
    still_holding(rig, t0, "udpin, both attacks at the daemon's port", sent)


def test_only_the_ground_station_changes_the_hold(rigs):
    """Layer 2 on its own: the flood reaches the daemon through the vehicle (its PARAM_SET,
    set-point and command are routed to 1/192 by the SITL as by ArduSub); DH_SYSID_ENFORCE
    (on by default) refuses them and says so. Opened (0), the same flood re-targets the hold:
    the layer is what stopped it."""
    rig = held(rigs)
    g = rig.gcs
    t0 = g.t
    sent = finish(rig, [start_attack(rig, rig.port, "flood", FLOOD_VIA_VEHICLE_HZ, "flood")])
    _, _, text = g.text("refused", since=t0)
    assert "42/" in text, text
    still_holding(rig, t0, "through the vehicle, from system 42", sent)
    assert g.set_param("DH_SYSID_ENFORCE", 0) == 0
    a = spawn([sys.executable, Path(__file__).parent / "attacker.py", rig.port, "flood",
               FLOOD_VIA_VEHICLE_HZ, 1.0], rig.dir / "open.stderr", stdout=subprocess.PIPE)
    g.wait("the attack to end", lambda: a.poll() is not None, limit_s=30)
    stop(a)
    assert g.read_param("DH_DEPTH") in (40.0, 50.0), "with DH_SYSID_ENFORCE 0 it gets in"


def test_a_second_source_behind_the_router_is_not_fused(rigs):
    """The second attack from the router's own address (another program behind the same
    mavlink-router): the autopilot's frame counter and clock give it away; dropped and
    reported."""
    rig = held(rigs, router=True)
    t0 = rig.gcs.t
    sent = finish(rig, [start_attack(rig, rig.relay.inject[1], "pressure", PRESSURE_HZ,
                                     "pressure")])
    _, _, text = rig.gcs.text("second source", since=t0)
    print(f"\nthe daemon said: {text}")
    still_holding(rig, t0, "pressure posing as 1/1 behind the router", sent)


def test_every_layer_at_once(rigs):
    """Both attacks by every path at once: at the daemon's port, through the router, and
    through the vehicle."""
    rig = held(rigs, router=True)
    t0 = rig.gcs.t
    attackers = [
        start_attack(rig, rig.daemon_port, "flood", FLOOD_HZ, "direct-flood"),
        start_attack(rig, rig.daemon_port, "pressure", PRESSURE_HZ, "direct-pressure"),
        start_attack(rig, rig.relay.inject[1], "pressure", PRESSURE_HZ, "router-pressure"),
        start_attack(rig, rig.port, "flood", FLOOD_VIA_VEHICLE_HZ, "vehicle-flood"),
    ]
    still_holding(rig, t0, "every path at once", finish(rig, attackers))


def test_signing_on_its_own_stops_both_attacks_behind_the_router(rigs, tmp_path):
    """Signing everywhere, with DH_SYSID_ENFORCE 0 so that signing alone stands between the
    flood through the vehicle and the hold; the fake pressure from the router's own address
    is unsigned telemetry (DH_SIGN_TLM 0)."""
    rig = held(rigs, params={"DH_SYSID_ENFORCE": 0}, router=True, signing=tmp_path)
    t0 = rig.gcs.t
    attackers = [
        start_attack(rig, rig.port, "flood", FLOOD_VIA_VEHICLE_HZ, "vehicle-flood"),
        start_attack(rig, rig.relay.inject[1], "pressure", PRESSURE_HZ, "router-pressure"),
        start_attack(rig, rig.daemon_port, "flood", FLOOD_HZ, "direct-flood"),
    ]
    sent = finish(rig, attackers)
    _, _, text = rig.gcs.text("not signed", since=t0)
    print(f"\nthe daemon said: {text}")
    still_holding(rig, t0, "signing everywhere, sysid not enforced", sent)
