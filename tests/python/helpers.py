"""Waiting for the SITL's messages with wall-clock limits, and reading the vehicle's own clock
(time_boot_ms): what the tests use instead of sleeps."""

import pytest

# Wall-clock limit of any wait: a correct SITL answers within milliseconds.
LIMIT_S = 20.0


def recv(conn, what, condition=None, limit_s=LIMIT_S):
    """The next message of type `what` (and `condition`), or fail after `limit_s` of wall time."""
    msg = conn.recv_match(type=what, condition=condition, blocking=True, timeout=limit_s)
    if msg is None:
        pytest.fail(f"no {what} from the SITL within {limit_s} s", pytrace=False)
    return msg


def vehicle_ms(conn) -> int:
    """The vehicle's clock (ms since boot), from its next ATTITUDE."""
    return recv(conn, "ATTITUDE").time_boot_ms


def wait_vehicle_ms(conn, ms: int):
    """Until the vehicle's own clock reads at least `ms`."""
    while vehicle_ms(conn) < ms:
        pass
