"""MAVProxy, scripted as an operator would type it, against the daemon through the vehicle:
`mavproxy.py --master udpout:<the SITL> --target-component 192`, then `param show DH_K*` and
`param set DH_K1 …`. MAVProxy fetches the daemon's whole list itself (its MAVLink FTP attempt
refused at once by the daemon, with no FTP timeout); the value it sets is
echoed, in force (read back by the suite's own ground station) and saved to the daemon's file.
Skips, saying why, only when MAVProxy could not be installed into the suite's venv."""

import queue
import re
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from conftest import param_table, saved_params, spawn, stop
from helpers import DAEMON

MAVPROXY = Path(sys.executable).parent / "mavproxy.py"
LIMIT_S = 60.0
# MAVProxy is a Python console: at the suite's usual ×10 the vehicle's 50 Hz streams reach it
# at 1500 messages a wall second, more than it reads, and the parameter list drowns in the
# loss. At ×2 it reads everything, as at ×1 on a vehicle.
SPEEDUP = 2.0


class Console:
    """A MAVProxy process fed on stdin; its output lines read by a thread."""

    def __init__(self, argv, directory):
        self.lines = queue.Queue()
        self.seen = []
        self.process = spawn(argv, directory / "mavproxy.stderr", stdout=subprocess.PIPE,
                             cwd=directory, stdin=subprocess.PIPE)
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self):
        for raw in self.process.stdout:
            self.lines.put(raw.decode(errors="replace").rstrip())

    def type(self, command):
        self.process.stdin.write(command.encode() + b"\n")
        self.process.stdin.flush()

    def expect(self, pattern, limit_s=LIMIT_S):
        """The first output line (from now on) matching `pattern`."""
        end = time.monotonic() + limit_s
        while time.monotonic() < end:
            try:
                line = self.lines.get(timeout=0.1)
            except queue.Empty:
                continue
            self.seen.append(line)
            match = re.search(pattern, line)
            if match:
                return match
        pytest.fail(f"MAVProxy never printed /{pattern}/; its last lines:\n"
                    + "\n".join(self.seen[-20:]), pytrace=False)


def mavproxy_or_skip():
    if MAVPROXY.is_file():
        return MAVPROXY
    log = Path(sys.executable).parent.parent / "mavproxy-install.log"
    why = log.read_text(errors="replace").strip().splitlines()[-1:] if log.is_file() else []
    reason = "MAVProxy did not install into the venv" + (f": {why[0]}" if why else "")
    print(reason)
    pytest.skip(reason)


def test_mavproxy_shows_and_sets_the_daemons_parameters(rigs, tmp_path):
    exe = mavproxy_or_skip()
    # MAVProxy speaks as system 254 here (the suite's own ground station is 255): the
    # daemon is told that 254 is its ground station (DH_SYSID_ENFORCE is on by default).
    rig = rigs(speedup=SPEEDUP, params={"DH_GCS_SYSID": 254})
    g = rig.gcs
    console = Console(
        [sys.executable, exe, "--master", f"udpout:127.0.0.1:{rig.port}",
         "--source-system", "254", "--target-system", "1", "--target-component", str(DAEMON),
         "--logfile", tmp_path / "mavproxy.tlog", "--state-basedir", tmp_path],
        tmp_path,
    )
    try:
        began = time.monotonic()
        count = int(console.expect(r"Received (\d+) parameters").group(1))
        fetched_s = time.monotonic() - began
        assert count == len(param_table()), "the whole list"
        # MAVProxy asks for the parameter file by MAVLink FTP first; the daemon refuses at once,
        # so MAVProxy falls back to the list without waiting for its FTP timeout.
        timeouts = [line for line in console.seen if "FTP" in line and "timed out" in line]
        assert not timeouts, timeouts
        console.type("param show DH_K*")
        shown = {}
        for name in ("DH_K1", "DH_K2", "DH_K3"):
            shown[name] = float(console.expect(rf"(?:^|> ){name}\s+(\S+)").group(1))
        defaults = {name: g.read_param(name) for name in shown}
        assert shown == pytest.approx(defaults)
        console.type("param set DH_K1 0.45")
        # The daemon's echo reaches every ground station on the vehicle, this one included.
        g.wait("the daemon's PARAM_VALUE DH_K1 = 0.45", lambda: any(
            m.param_id == "DH_K1" and m.param_value == pytest.approx(0.45)
            for m in g.daemon_params))
        # MAVProxy's own table takes the echo when its console gets to it.
        end = time.monotonic() + 10
        while True:
            console.type("param show DH_K1")
            value = float(console.expect(r"(?:^|> )DH_K1\s+(\S+)").group(1))
            if value == pytest.approx(0.45):
                break
            assert time.monotonic() < end, f"MAVProxy still shows DH_K1 = {value}"
            time.sleep(0.2)
        assert g.read_param("DH_K1") == pytest.approx(0.45), "in force on the daemon"
        end = time.monotonic() + 10
        while float(saved_params(rig.params_path).get("DH_K1", "nan")) != pytest.approx(0.45):
            assert time.monotonic() < end, rig.params_path.read_text()
            g.pump(0.05)
        print(f"\nMAVProxy: received {count} parameters in {fetched_s:.1f} s (FTP refused at "
              f"once), showed {shown}, set DH_K1 = 0.45 "
              f"(echoed, read back, saved)")
        console.type("exit")
    finally:
        stop(console.process)
