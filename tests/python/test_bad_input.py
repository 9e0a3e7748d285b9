"""Bad input at the daemon's own UDP port while it holds 10 m, from another program on the
same machine: random bytes, truncated and corrupted frames (spoofing the vehicle), and for 10 s
of wall time a flood of 2 000 valid messages a second from a system that is not its vehicle —
telemetry that would wreck the estimate if it were believed, set-points and commands for
another system. The daemon (`udpout` to the SITL) has its socket bound to the loopback and
connected to the SITL, so the kernel drops all of it: its .tlog shows none of it, depth stays
within 10 cm (the SITL's truth), and the daemon still answers through the vehicle. (Bad bytes
that do reach a socket are skipped frame by frame: tests/link_transport.rs and
src/link/frame.rs.)"""

import os
import random
import socket
import time

from pymavlink import mavutil
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from helpers import DAEMON, M

FLOOD_HZ = 2000
FLOOD_S = 10.0
BATCH_S = 0.01


def udp_ports(pid):
    """The local UDP ports of process `pid` (from /proc: Linux only)."""
    inodes = set()
    for fd in os.listdir(f"/proc/{pid}/fd"):
        try:
            target = os.readlink(f"/proc/{pid}/fd/{fd}")
        except OSError:
            continue
        if target.startswith("socket:["):
            inodes.add(target[len("socket:["):-1])
    ports = []
    for table in ("/proc/net/udp",):
        try:
            lines = open(table).read().splitlines()[1:]
        except OSError:
            continue
        for line in lines:
            fields = line.split()
            if fields[9] in inodes:
                ip, port = fields[1].split(":")
                ports.append((socket.inet_ntoa(bytes.fromhex(ip)[::-1]), int(port, 16)))
    return ports


def encoder(sysid, compid):
    return mavlink.MAVLink(None, srcSystem=sysid, srcComponent=compid)


def vehicle_frames():
    """Valid frames as the vehicle (1/1) would send them: ATTITUDE and SCALED_PRESSURE2
    saying the vehicle is upside down 40 m deep."""
    mav = encoder(1, 1)
    return [
        mavlink.MAVLink_attitude_message(1000, 3.0, -1.2, 0.5, 2.0, 2.0, 2.0).pack(mav),
        mavlink.MAVLink_scaled_pressure2_message(1000, 5000.0, 0.0, 1500, 0).pack(mav),
        mavlink.MAVLink_heartbeat_message(M.MAV_TYPE_SUBMARINE, M.MAV_AUTOPILOT_ARDUPILOTMEGA,
                                          0, 19, M.MAV_STATE_ACTIVE, 3).pack(mav),
    ]


def unrelated_frames():
    """Valid messages from system 42, none of them for the daemon's vehicle."""
    mav = encoder(42, 1)
    ignore_all_but_z = 0b110111111011
    return [
        mavlink.MAVLink_heartbeat_message(M.MAV_TYPE_SUBMARINE, M.MAV_AUTOPILOT_ARDUPILOTMEGA,
                                          M.MAV_MODE_FLAG_SAFETY_ARMED, 19,
                                          M.MAV_STATE_ACTIVE, 3).pack(mav),
        mavlink.MAVLink_attitude_message(5000, 2.5, 1.3, 0.0, 1.0, 1.0, 1.0).pack(mav),
        mavlink.MAVLink_scaled_pressure2_message(5000, 6000.0, 0.0, 1500, 0).pack(mav),
        mavlink.MAVLink_global_position_int_message(5000, 0, 0, 0, -40000, 0, 0, 0, 0).pack(mav),
        mavlink.MAVLink_set_position_target_global_int_message(
            5000, 42, DAEMON, M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, ignore_all_but_z,
            0, 0, -30.0, 0, 0, 0, 0, 0, 0, 0, 0).pack(mav),
        mavlink.MAVLink_param_set_message(42, DAEMON, b"DH_DEPTH", 30.0,
                                          M.MAV_PARAM_TYPE_REAL32).pack(mav),
        mavlink.MAVLink_command_long_message(42, 1, M.MAV_CMD_COMPONENT_ARM_DISARM, 0,
                                             0, 0, 0, 0, 0, 0, 0).pack(mav),
        mavlink.MAVLink_named_value_float_message(5000, b"DH_ZERR", 99.0).pack(mav),
    ]


def test_garbage_truncated_frames_and_a_flood_do_not_move_the_vehicle(rigs):
    # DH_LOG_TLOG = 1: the daemon logs what it received, to show the flood did not reach it.
    rig = rigs(depth=10.0, params={"DH_LOG_TLOG": 1})
    g = rig.gcs
    t0 = rig.engage()
    g.run_until(t0 + 20)
    ports = udp_ports(rig.daemon.pid)
    assert len(ports) == 1, f"the daemon's UDP ports: {ports}"
    assert ports[0][0] == "127.0.0.1", f"bound to the loopback for a loopback peer: {ports}"
    target = ("127.0.0.1", ports[0][1])
    rng = random.Random(11)
    sent = {"garbage": 0, "truncated": 0, "corrupted": 0, "flood": 0}
    t_start = g.t

    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:

        def send(kind, data):
            s.sendto(data, target)
            sent[kind] += 1

        # Random bytes, some starting with a MAVLink magic byte.
        for k in range(500):
            data = bytearray(rng.randbytes(rng.randint(1, 300)))
            data[0] = (0xFD, 0xFE, data[0])[k % 3]
            send("garbage", bytes(data))
            if k % 50 == 0:
                g.pump(0.001)
        # The vehicle's frames cut short, and whole with one byte flipped (a bad CRC).
        frames = vehicle_frames()
        for k in range(600):
            frame = bytearray(frames[k % len(frames)])
            if k % 2:
                send("truncated", bytes(frame[: rng.randint(1, len(frame) - 1)]))
            else:
                i = rng.randint(1, len(frame) - 1)
                frame[i] ^= 1 << rng.randint(0, 7)
                send("corrupted", bytes(frame))
            if k % 50 == 0:
                g.pump(0.001)

        # The flood: FLOOD_HZ messages a second, in batches, reading the vehicle in between.
        flood = unrelated_frames()
        beats = g.daemon_heartbeats
        start = time.monotonic()
        k = 0
        while (now := time.monotonic()) - start < FLOOD_S:
            due = int((now - start) * FLOOD_HZ)
            while sent["flood"] < due:
                send("flood", flood[k % len(flood)])
                k += 1
            end = now + BATCH_S
            while time.monotonic() < end:
                g.pump(0.001)
        rate = sent["flood"] / (time.monotonic() - start)
        assert sent["flood"] >= FLOOD_HZ * FLOOD_S * 0.95

    t_end = g.t
    g.run_until(t_end + 10)
    assert rig.daemon.poll() is None, f"the daemon exited:\n{rig.daemon_log()}"
    assert g.daemon_heartbeats > beats + 5, "its HEARTBEAT kept coming through the vehicle"
    assert g.read_param("DH_DEPTH") == 10.0, "no set-point from another system"
    assert g.read_param("DH_STATE") == 1, "still ENGAGED"
    assert rig.stop_daemon() == 0
    tlogs = list(rig.log_dir.rglob("*.tlog"))
    assert len(tlogs) == 1, tlogs
    log = mavutil.mavlink_connection(str(tlogs[0]))
    received, vehicle = 0, 0
    while (m := log.recv_msg()) is not None:
        received += m.get_srcSystem() == 42
        vehicle += m.get_srcSystem() == 1
    assert vehicle > 1000, f"the daemon logged {vehicle} messages of its vehicle"
    assert received == 0, f"the daemon received {received} of the flood"
    held = g.depths(t_start, t_end + 10)
    worst = max(abs(d - 10.0) for _, d in held)
    print(f"\n{sent}; flood {rate:.0f} messages/s for {FLOOD_S:.0f} s wall, {received} "
          f"of them received by the daemon "
          f"({t_end - t_start:.0f} s of vehicle time); |depth - 10 m| <= {100 * worst:.2f} cm "
          f"over {len(held)} samples")
    assert worst < 0.10
