"""The real ArduSub SITL beside the daemon, as a user runs them (`test_ardusub*.py`).

A rig is four processes and a ground station, each rig on its own SITL instance number `I`:

- `depthhold-sitl json-physics` on 127.0.0.1:(9002 + 10 I): the REMUS 100 physics ArduSub flies
  in lockstep, with its truth logged (`--log`, every 20 ms of physics time) and its control
  channel (`--control`) for SIM_ changes such as a buoyancy step;
- ArduSub itself, through the launcher `DEPTHHOLD_ARDUSUB` names (default
  `../shared/ardusub/run_ardusub.sh` beside the repository), with `sitl/ardusub-json.parm` and
  the rig's own defaults file; SERIAL0 sends to the ground station, SERIAL1 to the daemon
  (through an optional relay that can silence the autopilot's side, a link stall);
- `depthhold run --connect udpin:127.0.0.1:PORT`, a companion computer on SERIAL1;
- a pymavlink ground station (`helpers.Gcs`, sysid 255) listening where SERIAL0 sends: every
  message to the daemon goes through ArduSub's routing.

ArduSub's clock is the physics' timestamp (lockstep), so vehicle time is physics time. Its
GLOBAL_POSITION_INT is ArduSub's own depth estimate (not the truth): `Gcs.truth` holds it here.
The truth is the physics log.

`sitl/ardusub-json.parm` gives ArduSub the settings every test uses, with why: the fin outputs
at function 0, sea water, SIM_BAR2_RND 0.02 (the depth sensor's noise: ArduSub's default for it
is ten times a Bar30's, and a test that keeps the default says so by setting SIM_BAR2_RND 0.2
itself) and SIM_RATE_HZ 400 (one physics frame per ArduSub loop). A test's own settings go in a
second defaults file after it.
Every process is its own process group and is stopped in `close()` (SIGTERM, then SIGKILL).
"""

import os
import bisect
import csv
import json
import math
import signal
import socket
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import pytest

from conftest import REPO, daemon_binary, free_port, free_udp_port, sitl_binary, spawn, stop
from helpers import DAEMON, LIMIT_S, VEHICLE, Gcs, M

ARDUSUB_ENV = "DEPTHHOLD_ARDUSUB"
DEFAULT_LAUNCHER = REPO.parent / "shared" / "ardusub" / "run_ardusub.sh"
ARDUSUB_PARM = REPO / "sitl" / "ardusub-json.parm"
SCRIPTS = REPO / "scripts"
SPEEDUP = 8


def free_tcp_port():
    return free_port()


def tcp_url(port, limit_s=30.0):
    """`tcp:127.0.0.1:PORT` once ArduSub's TCP server there accepts (it opens at boot)."""
    end = time.monotonic() + limit_s
    while True:
        try:
            socket.create_connection(("127.0.0.1", port), timeout=1).close()
            return f"tcp:127.0.0.1:{port}"
        except OSError:
            assert time.monotonic() < end, f"ArduSub's TCP port {port} never opened"
            time.sleep(0.2)


def launcher():
    """The run_ardusub.sh to use, or skip the test saying why there is none."""
    path = Path(os.environ.get(ARDUSUB_ENV, DEFAULT_LAUNCHER))
    if not (path.is_file() and os.access(path, os.X_OK)):
        pytest.skip(f"no ArduSub SITL: {ARDUSUB_ENV} (default {DEFAULT_LAUNCHER}) names "
                    f"{path}, which is not an executable file")
    return path


def _udp_free(port):
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        try:
            s.bind(("127.0.0.1", port))
            return True
        except OSError:
            return False


_next_instance = [10 + os.getpid() % 40]


_held = {}


def _claim(i):
    """Hold instance `i` for this process (a lock file, released when the process ends):
    two pytest processes side by side (`tests/run`'s lanes) never pick the same one."""
    import fcntl
    if i in _held:
        return True
    try:
        f = open(Path(tempfile.gettempdir()) / f"depthhold-ardusub-instance-{i}.lock", "w")
    except OSError:
        return False
    try:
        fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        f.close()
        return False
    _held[i] = f
    return True


def free_instance():
    """A SITL instance number whose fixed ports (JSON 9002+10I, RC 5501+10I) are free and
    that no other process of the suite holds."""
    for _ in range(90):
        i = _next_instance[0]
        _next_instance[0] = 1 + i % 90
        if (_udp_free(9002 + 10 * i) and _udp_free(5501 + 10 * i)
                and _udp_free(9005 + 10 * i) and _claim(i)):
            return i
    raise RuntimeError("no free ArduSub SITL instance number")


class Physics:
    """The json-physics process: its control channel and its truth log."""

    def __init__(self, control_port, log_path):
        self.addr = ("127.0.0.1", control_port)
        self.log_path = log_path
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.settimeout(0.5)
        self._rows = []
        self._times = []
        self._read_at = 0

    def request(self, text):
        for _ in range(10):
            self.sock.sendto(text.encode(), self.addr)
            try:
                reply, _ = self.sock.recvfrom(4096)
                return reply.decode()
            except socket.timeout:
                continue
        pytest.fail(f"json-physics did not answer {text!r}", pytrace=False)

    def set(self, name, value):
        reply = self.request(f"set {name} {value}")
        assert reply.startswith("ok "), reply
        return float(reply.split()[2])

    def truth(self):
        return json.loads(self.request("truth"))

    def rows(self):
        """Every truth row logged so far: dicts of floats (t, depth, pitch_deg, stern_deg,
        pwm_s, ...), physics (= vehicle) time."""
        with open(self.log_path, newline="") as f:
            f.seek(self._read_at)
            if self._read_at == 0:
                header = f.readline()
                self._fields = header.strip().split(",")
            while True:
                line = f.readline()
                if not line.endswith("\n"):
                    break
                self._read_at = f.tell()
                values = line.strip().split(",")
                if len(values) == len(self._fields):
                    self._rows.append({k: float(v) for k, v in zip(self._fields, values)})
                    self._times.append(self._rows[-1]["t"])
        return self._rows

    def depth_at(self, t):
        """True depth (m below the surface) at vehicle time `t`, interpolated."""
        rows, times = self.rows(), self._times
        i = bisect.bisect_left(times, t)
        if i == 0 or i == len(rows):
            return math.nan
        a, b = rows[i - 1], rows[i]
        return a["depth"] + (b["depth"] - a["depth"]) * (t - a["t"]) / (b["t"] - a["t"])

    def close(self):
        self.sock.close()


class Relay:
    """A router between the autopilot and the daemon (`relay.py`, a process of its own): the
    autopilot sends to `port`, the relay forwards to the daemon's port and back. `stall(True)`
    drops what the autopilot sends (a telemetry stall: the daemon's commands still reach the
    autopilot); what is sent to `inject` reaches the daemon from the relay's address, as from
    a second program behind the same router. With `autopilot` (a port) and `hello` (bytes),
    the relay introduces itself to an autopilot that waits to be spoken to."""

    def __init__(self, daemon_port, log, autopilot=None, hello=b""):
        argv = [sys.executable, Path(__file__).parent / "relay.py", daemon_port]
        if autopilot is not None:
            argv += ["--autopilot", autopilot, "--hello", hello.hex()]
        self.process = spawn(argv, log, stdout=subprocess.PIPE)
        self.port, control, inject = map(int, self.process.stdout.readline().split())
        self.control = ("127.0.0.1", control)
        self.inject = ("127.0.0.1", inject)
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.settimeout(0.5)
        self.dropped = 0

    def stall(self, on):
        for _ in range(10):
            self.sock.sendto(f"stall {int(on)}".encode(), self.control)
            try:
                reply, _ = self.sock.recvfrom(100)
            except socket.timeout:
                continue
            self.dropped = int(reply.split()[1])
            return
        pytest.fail("the relay did not answer", pytrace=False)

    def close(self):
        stop(self.process)
        self.sock.close()


class Uart:
    """`depthhold-sitl uart`: a serial line at `baud` (0: unlimited, USB-like) between two
    pseudo-terminals, paced for an autopilot sped up `speedup` times; `autopilot` and
    `companion` are the two device paths. `unplug()` / `replug()` take the companion's
    device away and back (a USB autopilot rebooting)."""

    def __init__(self, directory: Path, baud, speedup, bit_errors=0.0):
        self.stats_path = directory / "uart.json"
        self.process = spawn(
            [sitl_binary(), "uart", "--baud", baud, "--speedup", speedup, "--dir",
             directory / "uart", "--stats", self.stats_path, "--bit-errors", bit_errors,
             "--status-every", 5, "--capture", directory / "line"],
            directory / "uart.stderr", stdout=subprocess.PIPE, stdin=subprocess.PIPE)
        paths = dict(self.process.stdout.readline().decode().split() for _ in range(2))
        self.autopilot, self.companion = paths["autopilot"], paths["companion"]

    def command(self, text):
        self.process.stdin.write(f"{text}\n".encode())
        self.process.stdin.flush()

    def unplug(self):
        self.command("unplug")

    def replug(self):
        self.command("replug")

    def stats(self):
        """The line's counters (totals since start; see `depthhold-sitl uart --stats`)."""
        for _ in range(50):
            try:
                return json.loads(self.stats_path.read_text())
            except (OSError, ValueError):
                time.sleep(0.1)
        pytest.fail("the uart wrote no statistics", pytrace=False)

    def close(self):
        stop(self.process)


# ArduSub's SERIALn_BAUD codes (AP_SerialManager): the baud in thousands, rounded.
SERIAL_BAUD_CODE = {57600: 57, 115200: 115, 921600: 921, 1500000: 1500}


class ArduSubRig:
    def __init__(self, directory: Path, speedup=SPEEDUP, params=None, ardusub=None,
                 scripts=False, relay=False, daemon=True, signing_key=None, serial=None,
                 bit_errors=0.0, keep_on_restart=False):
        """`serial` (a baud; 0 = unlimited, USB-like): SERIAL1 is a serial line
        (`depthhold-sitl uart`) instead of UDP, ArduSub limits its own output to the baud
        (SIM_BAUDLIMIT_EN, in its own time) and the daemon opens `serial:DEVICE:BAUD`."""
        self.dir = directory
        self.serial = serial
        self.bit_errors = bit_errors
        # The physics keeps the vehicle where it is when ArduSub reboots (json-physics
        # --keep-on-restart).
        self.keep_on_restart = keep_on_restart
        self.uart = None
        # (passphrase file, key bytes): ArduSub is given the key over SETUP_SIGNING, the
        # ground station signs with it, the daemon reads the file (none: it has no key).
        self.signing_key = signing_key
        self.dir.mkdir(parents=True, exist_ok=True)
        self.speedup = speedup
        self.instance = free_instance()
        self.scripts = scripts
        self.with_relay = relay
        self.with_daemon = daemon
        self.params_path = self.dir / "depthhold.parm"
        self.log_dir = self.dir / "logs"
        values = {"DH_DEPTH": 5.0}
        values.update(params or {})
        self.params_path.write_text("".join(f"{k} {v}\n" for k, v in values.items()))
        ap = {}
        if scripts:
            ap["SCR_ENABLE"] = 1
        if serial is not None:
            # With SIM_BAUDLIMIT_EN ArduPilot's SITL sends nothing on a UDP port (it sends
            # whole frames only, and a 1-ms tick's share of a baud is less than one): the
            # ground station is then on SERIAL2, a TCP server, at 1.5 Mbaud.
            ap.update({"SERIAL1_PROTOCOL": 2,
                       "SERIAL1_BAUD": SERIAL_BAUD_CODE[serial or 1500000],
                       "SIM_BAUDLIMIT_EN": 1 if serial else 0,
                       "SERIAL2_PROTOCOL": 2, "SERIAL2_BAUD": 1500})
        ap.update(ardusub or {})
        self.ardusub_parm = self.dir / "rig.parm"
        self.ardusub_parm.write_text("".join(f"{k} {v}\n" for k, v in ap.items()))
        self.procs = {}
        self.physics = None
        self.relay = None
        self.gcs = None

    # ----- starting and stopping -----

    def start(self):
        run = launcher()
        try:
            self._start(run)
        except BaseException:
            self.close()
            raise
        return self

    def _start(self, run):
        control = free_udp_port()
        truth = self.dir / "truth.csv"
        self.procs["physics"] = spawn(
            [sitl_binary(), "json-physics", "--listen", f"127.0.0.1:{9002 + 10 * self.instance}",
             "--status-every", "0", "--log", truth, "--control", f"127.0.0.1:{control}",
             *(["--keep-on-restart"] if self.keep_on_restart else [])],
            self.dir / "physics.stderr",
        )
        self.physics = Physics(control, truth)
        self.physics.truth()  # answering: the physics is up before ArduSub looks for it
        gcs_port, self.daemon_port = free_udp_port(), free_udp_port()
        serial1 = self.daemon_port
        if self.with_relay:
            self.relay = Relay(self.daemon_port, self.dir / "relay.stderr")
            serial1 = self.relay.port
        if self.serial is not None:
            self.uart = Uart(self.dir, self.serial, self.speedup, self.bit_errors)
            baud = self.serial or 1500000
            serial1_args = ["-P", f"{self.uart.autopilot}:{baud}"]
        else:
            serial1_args = ["-p", serial1]
        gcs_tcp = free_tcp_port() if self.serial is not None else None
        if gcs_tcp:
            serial1_args += ["-t", gcs_tcp]
        argv = [run, "-I", self.instance, "-s", self.speedup, "-u", gcs_port, *serial1_args,
                "-d", ARDUSUB_PARM, "-d", self.ardusub_parm]
        if self.scripts:
            argv += ["-S", SCRIPTS]
        self.procs["ardusub"] = spawn(argv, self.dir / "ardusub.log",
                                      stdout=open(self.dir / "ardusub.stdout", "wb"))
        self.gcs = Gcs(url=(tcp_url(gcs_tcp) if gcs_tcp else f"udpin:127.0.0.1:{gcs_port}"),
                       speedup=self.speedup)
        self.gcs.beat_in_background()
        self.gcs.wait("ArduSub's HEARTBEAT", lambda: self.gcs.t > 0, limit_s=60)
        if self.signing_key is not None:
            self.gcs.setup_signing(self.signing_key[1])
        # ArduSub's own depth at 10 Hz on the ground station's link (its default is 3 Hz).
        self.gcs.set_interval(M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT, 10)
        if self.with_daemon:
            self.start_daemon()


    def start_daemon(self, wait=True):
        signing = (["--signing-key", self.signing_key[0]]
                   if self.signing_key and self.signing_key[0] else [])
        connect = (f"serial:{self.uart.companion}:{self.serial or 1500000}" if self.uart
                   else f"udpin:127.0.0.1:{self.daemon_port}")
        self.procs["daemon"] = spawn(
            [daemon_binary(), "run", "--connect", connect,
             "--params", self.params_path, "--log", self.log_dir, *signing],
            self.dir / "daemon.stderr",
        )
        if wait:
            self.gcs.wait_daemon()

    def daemon_cpu_s(self):
        """CPU seconds the daemon has used (user + system, from /proc)."""
        fields = Path(f"/proc/{self.procs['daemon'].pid}/stat").read_text().rsplit(")", 1)[1]
        utime, stime = fields.split()[11:13]
        return (int(utime) + int(stime)) / os.sysconf("SC_CLK_TCK")

    def latencies_us(self, t0, t1):
        """The daemon's own latency log over ticks in [t0, t1] (vehicle time): per tick,
        the closing ATTITUDE's receipt → the tick's fin commands handed to the socket (one
        batch), and → that send returned (µs)."""
        files = sorted(self.log_dir.glob("*-latency.csv"))
        with open(files[-1], newline="") as f:
            rows = [r for r in csv.DictReader(f) if r.get("sent_ns")]
        rows = [r for r in rows if t0 <= float(r["t"]) <= t1]
        return ([int(r["handed_ns"]) / 1000 for r in rows],
                [int(r["sent_ns"]) / 1000 for r in rows])

    def kill_daemon(self, sig=signal.SIGKILL):
        process = self.procs.pop("daemon")
        os.killpg(process.pid, sig)
        process.wait(timeout=10)
        stop(process)

    def close(self):
        if self.gcs is not None:
            # For a look after the fact: ArduSub's own depth as the ground station heard it.
            (self.dir / "ardusub_depth.json").write_text(json.dumps(self.gcs.truth))
        # ArduSub before its physics (it exits when its parent dies; a SIGTERM before its
        # first physics frame is fine too).
        try:
            for name in ("daemon", "ardusub", "physics"):
                process = self.procs.pop(name, None)
                if process is not None:
                    stop(process)
        finally:
            for part in (self.relay, self.uart, self.physics, self.gcs):
                if part is not None:
                    part.close()

    # ----- flying -----

    def arm(self, limit_s=60.0):
        """Arm ArduSub as soon as its pre-arm checks pass (a fresh SITL refuses for the first
        seconds after boot)."""
        g = self.gcs
        end = time.monotonic() + limit_s
        while True:
            result = g.command_acked(M.MAV_CMD_COMPONENT_ARM_DISARM, 1.0)
            if result == M.MAV_RESULT_ACCEPTED:
                return
            assert time.monotonic() < end, f"ArduSub refused to arm: {result}"
            g.run_until(g.t + 0.5)

    def engage(self, tries=3):
        """Arm ArduSub and set DH_ENABLE = 1 through it (PARAM_SET sent up to `tries` times,
        1 s of vehicle time apart); the vehicle time the daemon said ENGAGED."""
        g = self.gcs
        since = g.t
        self.arm()
        assert g.set_param("DH_ENABLE", 1, tries=tries) == 1
        t, _, _ = g.text("ENGAGED", since=since)
        return t

    def ticks(self, until=None):
        """The daemon's tick log; with `until`, once it reaches that vehicle time."""
        return tick_log(self.log_dir, self.gcs, until)

    def zero(self, t0, t1):
        """The true depth of ArduSub's depth zero, as its GLOBAL_POSITION_INT reports depth
        (median of truth − ArduSub's depth over [t0, t1])."""
        gaps = [self.physics.depth_at(t) - d for t, d in self.gcs.truth if t0 <= t <= t1]
        gaps = [x for x in gaps if not math.isnan(x)]
        assert len(gaps) > 10, f"{len(gaps)} GLOBAL_POSITION_INT in [{t0}, {t1}]"
        return statistics.median(gaps)

    def hold_errors(self, t0, t1, zero):
        """True depth − the daemon's z_d at every engaged tick in [t0, t1] (m)."""
        out = []
        for r in self.ticks(until=t1):
            t = float(r["t"])
            if t0 <= t <= t1 and r["state"] == "ENGAGED":
                d = self.physics.depth_at(t)
                if not math.isnan(d):
                    out.append(d - zero - float(r["z_d"]))
        return out


def tick_log(log_dir, gcs, until=None):
    """A daemon's tick log (its CSV under `log_dir`, flushed every wall second): dicts per
    control tick, vehicle time `t`; with `until`, once it reaches that vehicle time (`gcs`
    is pumped meanwhile)."""
    end = time.monotonic() + LIMIT_S
    while True:
        files = sorted(p for p in log_dir.glob("*.csv") if "latency" not in p.name)
        rows = []
        if files:
            with open(files[-1], newline="") as f:
                rows = [r for r in csv.DictReader(f) if r.get("t")]
        if until is None or (rows and float(rows[-1]["t"]) >= until):
            return rows
        assert time.monotonic() < end, f"the tick log did not reach {until} s"
        gcs.pump(0.05)


def request_servo_outputs(g, hz=50):
    """SERVO_OUTPUT_RAW on the ground station's link; the list its hook fills with
    (vehicle time, servo9, servo10, servo11)."""
    rows = []

    def hook(m):
        if m.get_type() == "SERVO_OUTPUT_RAW" and m.get_srcComponent() == VEHICLE:
            rows.append((m.time_usec / 1e6, m.servo9_raw, m.servo10_raw, m.servo11_raw))

    g.hooks.append(hook)
    g.set_interval(M.MAVLINK_MSG_ID_SERVO_OUTPUT_RAW, hz)
    return rows


