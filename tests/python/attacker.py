"""A hostile program on the vehicle's network, run as a process of its own (so that its
sending does not share the test's interpreter lock):

    python attacker.py PORT KIND RATE SECONDS [--depth D]

sends RATE datagrams a second for SECONDS of wall time to 127.0.0.1:PORT and prints the
number sent. KIND:

- `flood`: the first attack of the security issue, from system 42 — a HEARTBEAT of an armed
  submarine, ATTITUDE upside down, SCALED_PRESSURE2 of 40 m, PARAM_SET DH_DEPTH 50 and
  SET_POSITION_TARGET_GLOBAL_INT to 40 m addressed to the daemon (1/192), a COMMAND_LONG for
  it, and garbage.
- `every-kind`: the hardening issue's flood, from system 42 — a valid frame of every kind the
  daemon reads (each of `Core::wants`, and the parameter and FTP requests), some addressed to
  it, and garbage (random bytes, a truncated frame, a bad CRC).
- `pressure`: the second — SCALED_PRESSURE2 posing as the autopilot (1/1), 3 m shallower than
  `--depth`, with the attacker's own frame counter and clock (it cannot see the autopilot's).
"""

import argparse
import os
import socket
import time

os.environ.setdefault("MAVLINK20", "1")

from pymavlink.dialects.v20 import ardupilotmega as mavlink  # noqa: E402

M = mavlink
DAEMON = 192
SURFACE_HPA = 1013.25
# BARO_SPEC_GRAV 1.0 (fresh water, ArduSub's default; the SITL's): 100 hPa per 1.0197 m.
HPA_PER_M = 98.0665


def flood_frames():
    mav = mavlink.MAVLink(None, srcSystem=42, srcComponent=1)
    ignore_all_but_z = 0b110111111011
    frames = [
        M.MAVLink_heartbeat_message(M.MAV_TYPE_SUBMARINE, M.MAV_AUTOPILOT_ARDUPILOTMEGA,
                                    M.MAV_MODE_FLAG_SAFETY_ARMED, 19, M.MAV_STATE_ACTIVE, 3),
        M.MAVLink_attitude_message(5000, 3.0, 1.3, 0.0, 1.0, 1.0, 1.0),
        M.MAVLink_scaled_pressure2_message(5000, SURFACE_HPA + 40 * HPA_PER_M, 0.0, 1500, 0),
        M.MAVLink_param_set_message(1, DAEMON, b"DH_DEPTH", 50.0, M.MAV_PARAM_TYPE_REAL32),
        M.MAVLink_set_position_target_global_int_message(
            5000, 1, DAEMON, M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, ignore_all_but_z,
            0, 0, -40.0, 0, 0, 0, 0, 0, 0, 0, 0),
        M.MAVLink_command_long_message(1, DAEMON, M.MAV_CMD_DO_SET_SERVO, 0,
                                       9, 1900, 0, 0, 0, 0, 0),
    ]
    packed = [f.pack(mav) for f in frames for _ in range(40)]
    packed.append(b"\xfd\x09\x00\x00\x07\x2a\x01" + os.urandom(20))
    return lambda k: packed[k % len(packed)]


def every_kind_frames():
    mav = mavlink.MAVLink(None, srcSystem=42, srcComponent=1)
    hpa = SURFACE_HPA + 5 * HPA_PER_M
    frames = [
        M.MAVLink_heartbeat_message(M.MAV_TYPE_SUBMARINE, M.MAV_AUTOPILOT_ARDUPILOTMEGA,
                                    M.MAV_MODE_FLAG_SAFETY_ARMED, 19, M.MAV_STATE_ACTIVE, 3),
        M.MAVLink_attitude_message(5000, 0.1, -0.2, 1.0, 0.01, 0.02, 0.03),
        M.MAVLink_scaled_pressure_message(5000, hpa, 0.0, 1500, 0),
        M.MAVLink_scaled_pressure2_message(5000, hpa, 0.0, 1500, 0),
        M.MAVLink_scaled_pressure3_message(5000, hpa, 0.0, 1500, 0),
        M.MAVLink_global_position_int_message(5000, 0, 0, -5000, -5000, 150, 0, 10, 0),
        M.MAVLink_vfr_hud_message(1.5, 1.5, 90, 50, -5.0, 0.1),
        M.MAVLink_local_position_ned_message(5000, 1.0, 2.0, 5.0, 1.5, 0.0, 0.1),
        M.MAVLink_command_ack_message(M.MAV_CMD_DO_SET_SERVO, M.MAV_RESULT_ACCEPTED),
        M.MAVLink_statustext_message(M.MAV_SEVERITY_INFO, b"flood"),
        M.MAVLink_param_value_message(b"BARO2_GND_PRESS", 90000.0, M.MAV_PARAM_TYPE_REAL32,
                                      1, 0),
        M.MAVLink_set_position_target_global_int_message(
            5000, 1, DAEMON, M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, 0b110111111011,
            0, 0, -40.0, 0, 0, 0, 0, 0, 0, 0, 0),
        M.MAVLink_set_position_target_local_ned_message(
            5000, 1, DAEMON, M.MAV_FRAME_LOCAL_NED, 0b110111111011,
            0, 0, 40.0, 0, 0, 0, 0, 0, 0, 0, 0),
        M.MAVLink_command_long_message(1, DAEMON, M.MAV_CMD_DO_SET_SERVO, 0,
                                       9, 1900, 0, 0, 0, 0, 0),
        M.MAVLink_command_int_message(1, DAEMON, 0, M.MAV_CMD_DO_CHANGE_SPEED, 0, 0,
                                      1, 3.0, 0, 0, 0, 0, 0),
        M.MAVLink_param_set_message(1, DAEMON, b"DH_DEPTH", 50.0, M.MAV_PARAM_TYPE_REAL32),
        M.MAVLink_param_request_read_message(1, DAEMON, b"DH_K1", -1),
        M.MAVLink_param_request_list_message(1, DAEMON),
        M.MAVLink_file_transfer_protocol_message(0, 1, DAEMON, bytes(251)),
    ]
    packed = [f.pack(mav) for f in frames]
    bad_crc = bytearray(packed[1])
    bad_crc[-1] ^= 0xFF
    packed += [bytes(bad_crc), packed[2][:9], os.urandom(40)]
    return lambda k: packed[k % len(packed)]


def pressure_frames(depth):
    mav = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    start = time.monotonic()
    press = SURFACE_HPA + (depth - 3.0) * HPA_PER_M

    def frame(_k):
        ms = int((time.monotonic() - start) * 1000)
        return M.MAVLink_scaled_pressure2_message(ms, press, 0.0, 1500, 0).pack(mav)

    return frame


def main():
    args = argparse.ArgumentParser()
    args.add_argument("port", type=int)
    args.add_argument("kind", choices=["flood", "every-kind", "pressure"])
    args.add_argument("rate", type=float)
    args.add_argument("seconds", type=float)
    args.add_argument("--depth", type=float, default=7.5)
    args = args.parse_args()
    frame = {"flood": flood_frames, "every-kind": every_kind_frames,
             "pressure": lambda: pressure_frames(args.depth)}[args.kind]()
    to = ("127.0.0.1", args.port)
    sent = 0
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        start = time.monotonic()
        while (elapsed := time.monotonic() - start) < args.seconds:
            due = int(elapsed * args.rate)
            while sent < due:
                try:
                    s.sendto(frame(sent), to)
                except OSError:
                    pass
                sent += 1
            time.sleep(0.001)
    print(sent, flush=True)


if __name__ == "__main__":
    main()
