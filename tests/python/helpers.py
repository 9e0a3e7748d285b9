"""The ground station of the pymavlink suite, and the vehicle's clock.

`Gcs` is a pymavlink connection to the SITL (sysid 255): everything it says to the daemon
(compid 192) is routed through the vehicle, as on a real ArduSub. Every message it receives
goes through `Gcs.pump`, which keeps the record the tests read:

- `t`: the vehicle's clock in seconds, from the vehicle's own `time_boot_ms` (ATTITUDE,
  SYSTEM_TIME, GLOBAL_POSITION_INT, ...). Tests wait for vehicle instants (`run_until`),
  never sleep in place of the vehicle; the only wall-clock values are limits on how long a
  wait may take.
- `truth`: (t, depth) from GLOBAL_POSITION_INT, the SITL's ground truth (relative_alt is minus
  the true depth below the vehicle's depth zero, where it zeroed its water sensor, as ArduSub
  reports it); `zero` is the truth's depth where the daemon's depth is zero (0 when the daemon
  takes the vehicle's zero).
- `texts`: every STATUSTEXT as (t, component, text); `named`: the daemon's NAMED_VALUE_FLOATs
  by name as (time_boot_ms / 1000, value); `daemon_params`: the daemon's PARAM_VALUEs.
"""

import bisect
import math
import threading
import time

import pytest
from pymavlink import mavutil

# Wall-clock limit of a wait for one message: a correct SITL answers within milliseconds.
LIMIT_S = 20.0
DAEMON = 192
VEHICLE = 1

M = mavutil.mavlink
_TIMED = {"ATTITUDE", "SYSTEM_TIME", "GLOBAL_POSITION_INT", "SCALED_PRESSURE2", "RC_CHANNELS"}


class Gcs:
    """On `udpout:127.0.0.1:port` (the bundled SITL serves there), or on `url` (a real
    ArduSub sends to a ground station listening on `udpin:127.0.0.1:PORT`)."""

    def __init__(self, port=None, sysid=255, compid=190, speedup=10.0, url=None):
        self.port = port
        self.speedup = speedup
        self.conn = mavutil.mavlink_connection(
            url or f"udpout:127.0.0.1:{port}", source_system=sysid, source_component=compid
        )
        # A HEARTBEAT every 0.5 s of vehicle time at most (ArduSub disarms 5 s of its time
        # after the last one from its ground station), every wall second at least.
        self.beat_every = min(1.0, 0.5 / max(speedup, 1.0))
        self.t = 0.0
        self.truth = []
        self.zero = 0.0
        self.texts = []
        self.named = {}
        self.daemon_params = []
        self.daemon_heartbeats = 0
        self.hooks = []
        self._last_beat = 0.0
        self.beat()

    def close(self):
        if getattr(self, "_beating", None) is not None:
            self._beating.set()
            self._beater.join(timeout=2)
        self.conn.close()

    def beat_in_background(self):
        """HEARTBEATs from a thread of their own, every `beat_every` of wall time, also
        while the test computes (a real ArduSub disarms 5 s of its time after its ground
        station's last one)."""
        self._beating = threading.Event()

        def run():
            while not self._beating.wait(self.beat_every):
                self.beat()

        self._beater = threading.Thread(target=run, daemon=True)
        self._beater.start()

    # ----- sending -----

    def beat(self):
        """A GCS HEARTBEAT (the vehicle forgets a client silent for 10 s)."""
        self.conn.mav.heartbeat_send(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0, 0)
        self._last_beat = time.monotonic()

    def command(self, cmd, *params, target=(VEHICLE, VEHICLE)):
        p = list(params) + [0.0] * (7 - len(params))
        self.conn.mav.command_long_send(target[0], target[1], cmd, 0, *p)

    def command_acked(self, cmd, *params, tries=3):
        """COMMAND_LONG to the vehicle until it is acknowledged; returns the result."""
        for _ in range(tries):
            self.command(cmd, *params)
            ack = self.recv(
                "COMMAND_ACK", lambda m: m.command == cmd and m.target_system == 255, limit_s=1.0,
                fail=False,
            )
            if ack is not None:
                return ack.result
        pytest.fail(f"no COMMAND_ACK for command {cmd} after {tries} tries", pytrace=False)

    def arm(self, armed=True):
        result = self.command_acked(M.MAV_CMD_COMPONENT_ARM_DISARM, 1.0 if armed else 0.0)
        assert result == M.MAV_RESULT_ACCEPTED, f"arming={armed} refused: {result}"

    def setup_signing(self, key):
        """Give the vehicle the key (SETUP_SIGNING, as MAVProxy's `signing setup` does; it
        must be disarmed), sign our frames with it, and wait for a signed frame back."""
        epoch_2015 = 1420070400
        stamp = int((time.time() - epoch_2015) * 100_000)
        self.conn.mav.setup_signing_send(VEHICLE, VEHICLE, key, stamp)
        self.conn.setup_signing(key, sign_outgoing=True)
        self.recv("HEARTBEAT", lambda m: m.get_srcComponent() == VEHICLE and m.get_signed())

    def set_interval(self, msg_id, hz):
        result = self.command_acked(M.MAV_CMD_SET_MESSAGE_INTERVAL, msg_id, 1e6 / hz)
        assert result == M.MAV_RESULT_ACCEPTED

    def set_param(self, name, value, component=DAEMON, tries=3):
        """PARAM_SET on (1, component) until a PARAM_VALUE of `name` comes back from it;
        returns the value it echoes (the old one when refused)."""
        kind = M.MAV_PARAM_TYPE_REAL32
        self.drain()
        for _ in range(tries):
            self.conn.mav.param_set_send(VEHICLE, component, name.encode(), value, kind)
            echo = self.param_echo(name, component, limit_s=1.0, fail=False)
            if echo is not None:
                return echo.param_value
        pytest.fail(f"no PARAM_VALUE {name} from component {component}", pytrace=False)

    def drain(self, most=10_000):
        """Record everything already received (so that an answer awaited next is not an old
        message of the same kind, e.g. from a list another ground station asked for)."""
        for _ in range(most):
            if self.pump(0.0005) is None:
                return

    def read_param(self, name, component=DAEMON):
        """PARAM_REQUEST_READ by name on (1, component); the value it answers."""
        self.drain()
        for _ in range(3):
            self.conn.mav.param_request_read_send(VEHICLE, component, name.encode(), -1)
            echo = self.param_echo(name, component, limit_s=1.0, fail=False)
            if echo is not None:
                return echo.param_value
        pytest.fail(f"no PARAM_VALUE {name} from component {component}", pytrace=False)

    def param_echo(self, name, component=DAEMON, limit_s=LIMIT_S, fail=True):
        return self.recv(
            "PARAM_VALUE",
            lambda m: m.get_srcComponent() == component and m.param_id == name,
            limit_s=limit_s,
            fail=fail,
        )

    # ----- receiving -----

    def pump(self, timeout=0.05):
        """Receive and record one message (None when nothing came within `timeout`)."""
        if time.monotonic() - self._last_beat > self.beat_every:
            self.beat()
        m = self.conn.recv_match(blocking=True, timeout=timeout)
        if m is None or m.get_type() == "BAD_DATA":
            return None
        src = (m.get_srcSystem(), m.get_srcComponent())
        kind = m.get_type()
        if src == (VEHICLE, VEHICLE) and kind in _TIMED:
            self.t = max(self.t, m.time_boot_ms / 1000.0)
        if kind == "GLOBAL_POSITION_INT" and src == (VEHICLE, VEHICLE):
            self.truth.append((m.time_boot_ms / 1000.0, -m.relative_alt / 1000.0))
        elif kind == "STATUSTEXT":
            self.texts.append((self.t, src[1], m.text))
        elif src[1] == DAEMON:
            if kind == "NAMED_VALUE_FLOAT":
                self.named.setdefault(m.name, []).append((m.time_boot_ms / 1000.0, m.value))
            elif kind == "PARAM_VALUE":
                self.daemon_params.append(m)
            elif kind == "HEARTBEAT":
                self.daemon_heartbeats += 1
        for hook in self.hooks:
            hook(m)
        return m

    def recv(self, kind, condition=None, limit_s=LIMIT_S, fail=True):
        """The next message of `kind` for which `condition` holds (all others are recorded)."""
        end = time.monotonic() + limit_s
        while time.monotonic() < end:
            m = self.pump(min(0.05, max(0.001, end - time.monotonic())))
            if m is not None and m.get_type() == kind and (condition is None or condition(m)):
                return m
        if fail:
            pytest.fail(f"no {kind} within {limit_s} s of wall time (vehicle {self.t:.1f} s)",
                        pytrace=False)
        return None

    def wait(self, what, predicate, limit_s=LIMIT_S):
        """Pump until `predicate()` holds."""
        end = time.monotonic() + limit_s
        while not predicate():
            if time.monotonic() > end:
                pytest.fail(f"timed out waiting for {what} (vehicle {self.t:.1f} s)",
                            pytrace=False)
            self.pump(0.01)

    def run_until(self, t):
        """Pump until the vehicle's clock reads `t` seconds."""
        limit = max(0.0, t - self.t) / self.speedup * 3.0 + LIMIT_S
        self.wait(f"vehicle time {t:.1f} s", lambda: self.t >= t, limit_s=limit)

    def text(self, needle, component=DAEMON, since=0.0, limit_s=LIMIT_S):
        """The first STATUSTEXT from `component` containing `needle` at or after `since`."""
        found = []

        def seen():
            found[:] = [x for x in self.texts if x[1] == component and x[0] >= since
                        and needle in x[2]]
            return bool(found)

        self.wait(f"a STATUSTEXT with {needle!r}", seen, limit_s=limit_s)
        return found[0]

    # ----- the record -----

    def depths(self, t0, t1):
        """(t, true depth below the daemon's zero) for t0 <= t <= t1."""
        return [(t, d - self.zero) for t, d in self.truth if t0 <= t <= t1]

    def depth_at(self, t):
        """The true depth below the zero at vehicle time `t`, linearly interpolated."""
        times = [x[0] for x in self.truth]
        i = bisect.bisect_left(times, t)
        if i == 0 or i == len(times):
            return math.nan
        (ta, da), (tb, db) = self.truth[i - 1], self.truth[i]
        if tb - ta > 0.5:
            return math.nan
        return da + (db - da) * (t - ta) / (tb - ta) - self.zero

    def wait_daemon(self):
        """Until the daemon's HEARTBEAT (1/192) has come through the vehicle."""
        count = self.daemon_heartbeats
        self.wait("the daemon's HEARTBEAT", lambda: self.daemon_heartbeats > count)


# ----- for the SITL-only tests, on a bare pymavlink connection -----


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


def rms(values):
    values = list(values)
    return math.sqrt(sum(v * v for v in values) / len(values)) if values else math.nan


def longest_against_the_plane(ticks, since, limit_deg):
    """The longest run (s, at 50 Hz) of engaged ticks from vehicle time `since` with the stern
    plane within 5 % of its limit `limit_deg` and the pitch turning against it by 0.5 deg/s:
    the fin check's premise (DH_FS_FIN_S). F_s < 0: a plane at +limit pushes the nose down."""
    run = longest = 0
    for r in ticks:
        stern = float(r["stern_deg"])
        against = (r["state"] == "ENGAGED" and float(r["t"]) >= since
                   and abs(stern) >= 0.95 * limit_deg
                   and float(r["q_dps"]) * math.copysign(1, stern) >= 0.5)
        run = run + 1 if against else 0
        longest = max(longest, run)
    return longest / 50
