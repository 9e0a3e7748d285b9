"""Fixtures of the pymavlink suite.

The session first builds the release binaries once (`cargo build --release --workspace
--bins`), so `pytest tests/python` also works on its own; with DEPTHHOLD_SITL_BIN and
DEPTHHOLD_BIN set (as `tests/run` sets them, to the binaries its `cargo test` built) it uses
those binaries and builds nothing. Each test gets fresh processes on free loopback ports:

- `sitl`, `gcs`: a bare `depthhold-sitl serve --speedup 10` and a pymavlink connection to it.
- `rigs`: a factory of `Rig`s — a SITL, the daemon `depthhold run --connect udpout:<the SITL>`
  (or, with `router=True`, `--connect udpin:PORT` behind a router process, `relay.py`, that
  stands for mavlink-router on the companion computer)
  with a temporary params file and `--log` directory, and a `helpers.Gcs` ground station
  (sysid 255) connected to the SITL's port, so every message to the daemon is routed through
  the vehicle as on a real ArduSub. A rig starts at the surface or under water at cruise
  speed; either way the daemon takes its depth zero from the vehicle (BARO2_GND_PRESS, which
  the SITL zeroes where the hull floats, as ArduSub does at boot).

Teardown always runs: every process is the leader of its own process group and is stopped with
SIGTERM to the group (the daemon then puts the fins neutral), then SIGKILL; in `finally`
blocks, from an atexit hook for anything left, and through the kernel's parent-death signal
when pytest itself is killed.
"""

import os

# MAVLink 2 framing before pymavlink is imported (the SITL speaks MAVLink 2).
os.environ.setdefault("MAVLINK20", "1")

import atexit
import ctypes
import selectors
import signal
import socket
import subprocess
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import pytest
from pymavlink import mavutil

from helpers import LIMIT_S, Gcs

REPO = Path(__file__).resolve().parents[2]
SPEEDUP = 10
SEED = 7

_LIVE = set()


@pytest.fixture(scope="session", autouse=True)
def release_binaries():
    """Build `depthhold` and `depthhold-sitl` (release) once per session."""
    if os.environ.get("DEPTHHOLD_BIN") and os.environ.get("DEPTHHOLD_SITL_BIN"):
        return
    jobs = os.environ.get("CARGO_BUILD_JOBS", "2")
    try:
        built = subprocess.run(
            ["cargo", "build", "--release", "--workspace", "--bins", "-j", jobs],
            cwd=REPO, capture_output=True, text=True,
        )
    except FileNotFoundError:
        pytest.fail("cargo is not on PATH: it builds the binaries under test", pytrace=False)
    if built.returncode != 0:
        pytest.fail(f"cargo build failed:\n{built.stderr[-4000:]}", pytrace=False)


def _binary(env, name) -> Path:
    override = os.environ.get(env)
    target = REPO / os.environ.get("CARGO_TARGET_DIR", "target")
    path = Path(override) if override else target / "release" / name
    if not path.is_file():
        pytest.fail(
            f"{path} does not exist (set {env} to a built binary, or unset it to build)",
            pytrace=False,
        )
    return path


def sitl_binary() -> Path:
    return _binary("DEPTHHOLD_SITL_BIN", "depthhold-sitl")


def daemon_binary() -> Path:
    return _binary("DEPTHHOLD_BIN", "depthhold")


def param_table():
    """(index, name, default) of every row `depthhold params` prints."""
    out = subprocess.run([daemon_binary(), "params"], check=True, capture_output=True,
                         text=True).stdout
    rows = []
    for line in out.splitlines():
        fields = line.split()
        if fields and fields[0].isdigit():
            rows.append((int(fields[0]), fields[1], float(fields[3])))
    return rows


def saved_params(path: Path):
    """NAME -> value text of a .parm file (comments and blank lines skipped)."""
    return dict(line.split()[:2] for line in path.read_text().splitlines()
                if line.strip() and not line.lstrip().startswith("#"))


# Loopback ports for the suite's processes come from under the kernel's ephemeral range
# (net.ipv4.ip_local_port_range, 32768-60999 by default): a socket any process binds to port 0
# (a relay's, a Rust test's, pymavlink's own) is given a port of that range, so it cannot take
# a port handed out here between the check and the use. (Port 0 here once did: a relay took
# the ground station's port in the gap.) The range is cut into blocks of PORT_BLOCK, each held
# by one pytest process through a lock file, so the lanes of `tests/run` never share one.
PORT_LOW = 12000
PORT_BLOCK = 1000
_port_block = {}


def _ephemeral_low() -> int:
    try:
        return int(Path("/proc/sys/net/ipv4/ip_local_port_range").read_text().split()[0])
    except (OSError, ValueError, IndexError):
        return 32768


def _bindable(port) -> bool:
    for kind in (socket.SOCK_DGRAM, socket.SOCK_STREAM):
        with socket.socket(socket.AF_INET, kind) as s:
            try:
                s.bind(("127.0.0.1", port))
            except OSError:
                return False
    return True


def _claim_port_block():
    import fcntl
    blocks = (_ephemeral_low() - PORT_LOW) // PORT_BLOCK
    for k in range(blocks):
        b = (os.getpid() + k) % blocks
        f = open(Path(tempfile.gettempdir()) / f"depthhold-test-ports-{PORT_LOW + b * PORT_BLOCK}.lock", "w")
        try:
            fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            f.close()
            continue
        _port_block.update(file=f, low=PORT_LOW + b * PORT_BLOCK, next=0)
        return
    raise RuntimeError(f"no free block of {PORT_BLOCK} test ports under {_ephemeral_low()}")


def free_port() -> int:
    """A loopback port free for both UDP and TCP that no other process of the suite is handed
    and that no port-0 socket can take."""
    if not _port_block:
        _claim_port_block()
    for _ in range(PORT_BLOCK):
        port = _port_block["low"] + _port_block["next"]
        _port_block["next"] = (_port_block["next"] + 1) % PORT_BLOCK
        if _bindable(port):
            return port
    raise RuntimeError(f"no free port left in {_port_block['low']}+{PORT_BLOCK}")


def free_udp_port() -> int:
    return free_port()


def _die_with_parent():
    """In the child before exec: SIGKILL it when the parent (pytest) dies, however it dies."""
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        pr_set_pdeathsig = 1
        libc.prctl(pr_set_pdeathsig, signal.SIGKILL)
    except (OSError, AttributeError):
        pass  # not Linux: the fixtures' teardown still stops it


def spawn(argv, log: Path, stdout=subprocess.DEVNULL, cwd=None, stdin=subprocess.DEVNULL):
    """Start `argv` as the leader of a new process group, stderr to `log`."""
    with open(log, "wb") as err:
        process = subprocess.Popen(
            [str(a) for a in argv],
            stdout=stdout,
            stderr=err,
            stdin=stdin,
            cwd=cwd,
            start_new_session=True,
            preexec_fn=_die_with_parent,
        )
    _LIVE.add(process)
    return process


def stop(process: subprocess.Popen, grace_s=5.0):
    """SIGTERM to its group, SIGKILL after `grace_s`; returns its exit status."""
    try:
        if process.poll() is None:
            try:
                os.killpg(process.pid, signal.SIGTERM)
            except ProcessLookupError:
                pass
            try:
                process.wait(timeout=grace_s)
            except subprocess.TimeoutExpired:
                os.killpg(process.pid, signal.SIGKILL)
                process.wait(timeout=5)
        return process.returncode
    finally:
        _LIVE.discard(process)
        for stream in (process.stdout, process.stdin):
            if stream:
                stream.close()


@atexit.register
def _stop_leftovers():
    for process in list(_LIVE):
        try:
            os.killpg(process.pid, signal.SIGKILL)
        except (ProcessLookupError, PermissionError):
            pass
        _LIVE.discard(process)


def start_sitl(directory: Path, speedup=SPEEDUP, depth=0.0, seed=SEED):
    """A `depthhold-sitl serve` on a free port; returns (process, port). Under water (`depth`
    > 0) it starts level at cruise speed."""
    port = free_udp_port()
    argv = [sitl_binary(), "serve", "--listen", f"127.0.0.1:{port}", "--speedup", speedup,
            "--seed", seed, "--status-every", "0"]
    if depth > 0:
        scenario = directory / "start.toml"
        scenario.write_text(
            "duration_s = 3600.0\n[plant]\n"
            f"initial = {{ depth_m = {depth}, u_mps = 1.54 }}\n"
        )
        argv += ["--scenario", scenario]
    log = directory / "sitl.stderr"
    process = spawn(argv, log, stdout=subprocess.PIPE)
    try:
        _wait_ready(process, port, log)
    except BaseException:
        stop(process)
        raise
    return process, port


def _wait_ready(process: subprocess.Popen, port: int, log: Path):
    """Until the SITL prints the address it serves on (or fails to start)."""
    selector = selectors.DefaultSelector()
    selector.register(process.stdout, selectors.EVENT_READ)
    deadline = time.monotonic() + LIMIT_S
    while time.monotonic() < deadline:
        if not selector.select(timeout=0.1):
            if process.poll() is not None:
                break
            continue
        line = process.stdout.readline().decode(errors="replace")
        if not line:
            break
        if f"127.0.0.1:{port}" in line:
            return
    raise RuntimeError(
        f"depthhold-sitl did not start (exit {process.poll()}): {log.read_text(errors='replace')}"
    )


class Rig:
    """A SITL, the daemon beside it, and a ground station on the SITL's port."""

    def __init__(self, directory: Path, depth=0.0, params=None, seed=SEED, speedup=SPEEDUP,
                 router=False, signing_key=None):
        self.dir = directory
        self.router = router
        self.signing_key = signing_key
        self.relay = None
        self.dir.mkdir(parents=True, exist_ok=True)
        self.depth = depth
        self.speedup = speedup
        self.seed = seed
        self.sitl = None
        self.daemon = None
        self.gcs = None
        self.params_path = self.dir / "depthhold.parm"
        self.log_dir = self.dir / "logs"
        values = {"DH_DEPTH": 10.0}
        values.update(params or {})
        self.params_path.write_text("".join(f"{k} {v}\n" for k, v in values.items()))

    def start(self):
        self.sitl, self.port = start_sitl(self.dir, self.speedup, self.depth, self.seed)
        self.gcs = Gcs(self.port, speedup=self.speedup)
        self.start_daemon()
        # The truth at 20 Hz of vehicle time (ArduSub's default POSITION rate is 3 Hz).
        self.gcs.set_interval(mavutil.mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT, 20)
        return self

    def start_daemon(self):
        if self.router:
            from ardusub import Relay

            if self.relay is None:
                self.daemon_port = free_udp_port()
            connect = f"udpin:127.0.0.1:{self.daemon_port}"
        else:
            connect = f"udpout:127.0.0.1:{self.port}"
        signing = ["--signing-key", self.signing_key] if self.signing_key else []
        self.daemon = spawn(
            [daemon_binary(), "run", "--connect", connect,
             "--params", self.params_path, "--log", self.log_dir, *signing],
            self.dir / "daemon.stderr",
        )
        if self.router and self.relay is None:
            # The router introduces itself to the SITL, which then streams to it.
            mav = mavutil.mavlink.MAVLink(None, srcSystem=1, srcComponent=191)
            hello = mav.heartbeat_encode(mavutil.mavlink.MAV_TYPE_ONBOARD_CONTROLLER,
                                         mavutil.mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0).pack(mav)
            self.relay = Relay(self.daemon_port, self.dir / "relay.stderr", autopilot=self.port,
                               hello=hello)
        self.gcs.wait_daemon()

    def stop_daemon(self):
        """SIGTERM; returns the exit status."""
        status = stop(self.daemon)
        self.daemon = None
        return status

    def engage(self):
        """Arm the vehicle and set DH_ENABLE = 1 (as a ground station would); returns the
        vehicle time it engaged at."""
        since = self.gcs.t
        self.gcs.arm(True)
        assert self.gcs.set_param("DH_ENABLE", 1) == 1
        t, _, _ = self.gcs.text("ENGAGED", since=since)
        return t

    def daemon_log(self):
        return (self.dir / "daemon.stderr").read_text(errors="replace")

    def close(self):
        try:
            if self.daemon is not None:
                self.stop_daemon()
        finally:
            try:
                if self.relay is not None:
                    self.relay.close()
                if self.sitl is not None:
                    stop(self.sitl)
            finally:
                if self.gcs is not None:
                    self.gcs.close()


@pytest.fixture
def rigs(tmp_path):
    """Make rigs with `rigs(depth=..., params={...})`; all are torn down after the test."""
    made = []

    def make(**kwargs):
        rig = Rig(tmp_path / f"rig{len(made)}", **kwargs)
        made.append(rig)
        return rig.start()

    try:
        yield make
    finally:
        for rig in reversed(made):
            rig.close()


@pytest.fixture
def ardusub_rigs(tmp_path):
    """Make real-ArduSub rigs with `ardusub_rigs(params={...}, ardusub={...}, ...)`
    (`ardusub.ArduSubRig`); skipped, with the reason, when there is no ArduSub SITL."""
    from ardusub import ArduSubRig, launcher

    launcher()
    made = []

    def make(**kwargs):
        rig = ArduSubRig(tmp_path / f"ardusub{len(made)}", **kwargs)
        made.append(rig)
        return rig.start()

    try:
        yield make
    finally:
        for rig in reversed(made):
            rig.close()


@dataclass
class Sitl:
    process: subprocess.Popen
    port: int
    speedup: float


@pytest.fixture
def sitl(tmp_path):
    """A bare `depthhold-sitl serve` on 127.0.0.1:<free port> at --speedup 10."""
    process, port = start_sitl(tmp_path)
    try:
        yield Sitl(process, port, SPEEDUP)
    finally:
        stop(process)


@pytest.fixture
def gcs(sitl):
    """A pymavlink ground station (sysid 255) connected to the bare SITL."""
    conn = mavutil.mavlink_connection(
        f"udpout:127.0.0.1:{sitl.port}", source_system=255, source_component=190
    )
    try:
        # udpout: the SITL learns about us from our first datagram.
        conn.mav.heartbeat_send(
            mavutil.mavlink.MAV_TYPE_GCS, mavutil.mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0
        )
        yield conn
    finally:
        conn.close()
