"""pymavlink against `depthhold-sitl serve`: the SITL looks like ArduSub to pymavlink's own
helpers — its heartbeat is a submarine on ArduPilot, `param_set_send` gets a PARAM_VALUE echo
with the new value, and a refused value echoes the old one — and its clock runs at the
requested speed-up, read from time_boot_ms."""

import time

from helpers import recv, vehicle_ms, wait_vehicle_ms
from pymavlink import mavutil


def vehicle_heartbeat(conn):
    return recv(
        conn,
        "HEARTBEAT",
        condition="HEARTBEAT.get_srcSystem() == 1 and HEARTBEAT.get_srcComponent() == 1",
    )


def param_value(conn, name):
    """The next PARAM_VALUE of `name` (pymavlink gives param_id as str)."""
    return recv(conn, "PARAM_VALUE", condition=f"PARAM_VALUE.param_id == '{name}'")


def test_heartbeat_is_ardusub(gcs):
    hb = vehicle_heartbeat(gcs)
    assert hb.type == mavutil.mavlink.MAV_TYPE_SUBMARINE == 12
    assert hb.autopilot == mavutil.mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA == 3
    assert hb.custom_mode == 19, "boots in MANUAL"
    assert not hb.base_mode & mavutil.mavlink.MAV_MODE_FLAG_SAFETY_ARMED, "boots disarmed"
    # pymavlink recognised the vehicle and targets its system from now on (every component).
    assert gcs.target_system == 1
    assert gcs.flightmode == "MANUAL", "pymavlink names ArduSub's mode"


def test_param_set_is_echoed_and_a_refused_value_echoes_the_old_one(gcs):
    vehicle_heartbeat(gcs)
    gcs.param_set_send("SIM_BUOYANCY", 3.5)
    assert param_value(gcs, "SIM_BUOYANCY").param_value == 3.5
    # Outside the parameter's range: refused, the echo carries the value still in force.
    gcs.param_set_send("SIM_BUOYANCY", 5000.0)
    assert param_value(gcs, "SIM_BUOYANCY").param_value == 3.5
    # An integer parameter comes back as ArduPilot sends it (C-cast float, typed INT32).
    gcs.param_set_send("SERVO9_FUNCTION", 62, mavutil.mavlink.MAV_PARAM_TYPE_INT32)
    echo = param_value(gcs, "SERVO9_FUNCTION")
    assert (echo.param_value, echo.param_type) == (62.0, mavutil.mavlink.MAV_PARAM_TYPE_INT32)
    # Still in force a vehicle second later, read back by name.
    wait_vehicle_ms(gcs, vehicle_ms(gcs) + 1000)
    gcs.param_fetch_one("SIM_BUOYANCY")
    assert param_value(gcs, "SIM_BUOYANCY").param_value == 3.5


def test_vehicle_time_runs_at_the_speedup(gcs, sitl):
    vehicle_heartbeat(gcs)
    start_ms = vehicle_ms(gcs)
    wall_start = time.monotonic()
    # Two vehicle seconds, read from the vehicle's clock.
    wait_vehicle_ms(gcs, start_ms + 2000)
    wall = time.monotonic() - wall_start
    # 2 s of vehicle time at 10x is 0.2 s of wall time: not all at once (no burst), and well
    # before real time would have taken. Both bounds loose: the first sample read may have
    # waited in a socket buffer on a busy machine (0.189 s was measured beside three other test
    # lanes). The pacing itself, to the millisecond against the SITL's own clock, is
    # `sitl/tests/serve_speedup.rs`'s.
    assert 0.1 < wall < 1.5, f"2 vehicle seconds took {wall:.3f} s of wall time at {sitl.speedup}x"
