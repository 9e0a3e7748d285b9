"""Fixtures of the pymavlink suite: a `depthhold-sitl serve` process per test, started from
the release binary that `tests/run` builds (override with DEPTHHOLD_SITL_BIN), on a free
loopback UDP port, at --speedup 10, and always torn down — also when the test fails, and
(through the kernel's parent-death signal) also when pytest itself is killed.

Times in tests come from the vehicle's time_boot_ms, never from sleeps: the helpers here
wait for messages with wall-clock limits only.
"""

import os

# MAVLink 2 framing before pymavlink is imported (the SITL speaks MAVLink 2).
os.environ.setdefault("MAVLINK20", "1")

import ctypes
import selectors
import signal
import socket
import subprocess
import time
from dataclasses import dataclass
from pathlib import Path

import pytest
from pymavlink import mavutil

from helpers import LIMIT_S

REPO = Path(__file__).resolve().parents[2]
SPEEDUP = 10


def sitl_binary() -> Path:
    override = os.environ.get("DEPTHHOLD_SITL_BIN")
    path = Path(override) if override else REPO / "target" / "release" / "depthhold-sitl"
    if not path.is_file():
        pytest.fail(
            f"{path} does not exist: run tests/run (it builds the release binaries first)",
            pytrace=False,
        )
    return path


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _die_with_parent():
    """In the child before exec: SIGKILL it when the parent (pytest) dies, however it dies."""
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        pr_set_pdeathsig = 1
        libc.prctl(pr_set_pdeathsig, signal.SIGKILL)
    except (OSError, AttributeError):
        pass  # not Linux: the fixture's teardown still stops it


@dataclass
class Sitl:
    process: subprocess.Popen
    port: int
    speedup: float
    log: Path


@pytest.fixture
def sitl(tmp_path):
    """A running `depthhold-sitl serve` on 127.0.0.1:<free port> at --speedup 10."""
    port = free_udp_port()
    log = tmp_path / "sitl.stderr"
    with open(log, "wb") as err:
        process = subprocess.Popen(
            [
                str(sitl_binary()),
                "serve",
                "--listen",
                f"127.0.0.1:{port}",
                "--speedup",
                str(SPEEDUP),
                "--status-every",
                "0",
            ],
            stdout=subprocess.PIPE,
            stderr=err,
            stdin=subprocess.DEVNULL,
            start_new_session=True,
            preexec_fn=_die_with_parent,
        )
    try:
        _wait_ready(process, port, log)
        yield Sitl(process, port, SPEEDUP, log)
    finally:
        _stop(process)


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


def _stop(process: subprocess.Popen):
    if process.poll() is None:
        try:
            os.killpg(process.pid, signal.SIGTERM)
        except ProcessLookupError:
            pass
        try:
            process.wait(timeout=5)
        except subprocess.TimeoutExpired:
            os.killpg(process.pid, signal.SIGKILL)
            process.wait(timeout=5)
    if process.stdout:
        process.stdout.close()


@pytest.fixture
def gcs(sitl):
    """A pymavlink ground station (sysid 255) connected to the SITL, vehicle heartbeat seen."""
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
