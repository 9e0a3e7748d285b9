"""The daemon's parameters through pymavlink's own helpers, routed through the vehicle as a
ground station sees them: the whole list (`param_fetch_all`) with the count and indices of
`depthhold params`, reads by name and by index (`param_fetch_one`), a set echoed (`mavparm`'s
`mavset`), refusals that keep the old value and say why in a STATUSTEXT, the params file on
disk, and the value still there after the daemon restarts."""

import math
import time

import pytest
from pymavlink import mavparm

from conftest import param_table, saved_params
from helpers import DAEMON, LIMIT_S, M, VEHICLE


def for_daemon(g):
    """Point pymavlink's helpers (which use target_system/target_component) at the daemon."""
    g.conn.target_system = VEHICLE
    g.conn.target_component = DAEMON


def fetch_one(g, key, tries=5):
    """`param_fetch_one(key)` (a name, or an index) until the daemon's PARAM_VALUE answers it,
    retried every 2 s as a ground station does (at ×10 the vehicle's 50 Hz streams reach this
    Python ground station at 1500 messages a second, and a busy machine drops some)."""
    by_index = isinstance(key, int)
    for _ in range(tries):
        g.conn.param_fetch_one(key)
        m = g.recv(
            "PARAM_VALUE",
            lambda m: m.get_srcComponent() == DAEMON
            and (m.param_index == key if by_index else m.param_id == key),
            limit_s=2.0,
            fail=False,
        )
        if m is not None:
            return m
    pytest.fail(f"no PARAM_VALUE {key} from the daemon after {tries} requests", pytrace=False)


def refusal(g, send, name):
    """Send a refused PARAM_SET; the PARAM_VALUE echo (None if there is none) and the
    daemon's STATUSTEXT lines that explain it, joined."""
    start = len(g.texts)
    send()
    echo = g.param_echo(name, limit_s=2.0, fail=False)

    def new_texts():
        return [text for _, comp, text in g.texts[start:] if comp == DAEMON]

    g.wait(f"a STATUSTEXT about {name}", lambda: any(name in t for t in new_texts()))
    g.run_until(g.t + 0.5)  # the rest of a long explanation
    return echo, " ".join(new_texts())


def test_parameters_with_pymavlink_helpers_persist_across_a_restart(rigs):
    rig = rigs()
    g = rig.gcs
    for_daemon(g)
    rows = param_table()

    # The whole list: every index once, the count of the table, names at their indices.
    g.conn.param_fetch_all()
    seen = {}
    g.wait(
        f"{len(rows)} PARAM_VALUEs",
        lambda: len({m.param_index for m in g.daemon_params}) >= len(rows),
    )
    for m in g.daemon_params:
        seen[m.param_index] = (m.param_id, m.param_value, m.param_count)
    assert {c for _, _, c in seen.values()} == {len(rows)}, "param_count is the table's"
    assert sorted(seen) == [i for i, _, _ in rows] == list(range(len(rows)))
    for index, name, default in rows:
        got_name, value, _ = seen[index]
        assert got_name == name
        if name not in ("DH_DEPTH", "DH_STATE", "DH_SURF_PRESS"):
            assert value == pytest.approx(default, rel=1e-4, abs=1e-6), name
    # pymavlink's own record of the component, as a ground station keeps it.
    assert len(g.conn.param_state[(VEHICLE, DAEMON)].params) == len(rows)
    print(f"\nparam_fetch_all: {len(rows)} parameters, indices 0..{len(rows) - 1}")

    # Read by name and by index.
    k1_index = next(i for i, n, _ in rows if n == "DH_K1")
    k1_default = next(d for _, n, d in rows if n == "DH_K1")
    by_name = fetch_one(g, "DH_K1")
    assert by_name.param_index == k1_index
    by_index = fetch_one(g, k1_index)
    assert by_index.param_id == "DH_K1"
    assert by_index.param_value == pytest.approx(k1_default)

    # Set with mavparm (it retries until the PARAM_VALUE echo): the echo carries the value.
    new = 0.55
    assert mavparm.MAVParmDict().mavset(g.conn, "DH_K1", new, retries=5)
    assert fetch_one(g, "DH_K1").param_value == pytest.approx(new)

    # Refused: out of range, NaN, wrong kind — the echo keeps the old value, and a STATUSTEXT
    # names the parameter and the rule. Unknown: a STATUSTEXT only.
    echo, why = refusal(g, lambda: g.conn.param_set_send("DH_K1", 1e6), "DH_K1")
    assert echo is not None and echo.param_value == pytest.approx(new)
    assert "DH_K1" in why and "outside" in why
    print(f"out of range: {why!r}")
    echo, why = refusal(g, lambda: g.conn.param_set_send("DH_K1", math.nan), "DH_K1")
    assert echo is not None and echo.param_value == pytest.approx(new)
    assert "DH_K1" in why and "finite" in why
    print(f"NaN: {why!r}")
    echo, why = refusal(g, lambda: g.conn.param_set_send("DH_ENABLE", 0.5), "DH_ENABLE")
    assert echo is not None and echo.param_value == 0
    assert "integer" in why
    print(f"fractional integer: {why!r}")
    echo, why = refusal(g, lambda: g.conn.param_set_send("DH_NO_SUCH", 1.0), "DH_NO_SUCH")
    assert echo is None, "an unknown name gets no PARAM_VALUE"
    assert "no such parameter" in why
    print(f"unknown: {why!r}")
    assert fetch_one(g, "DH_K1").param_value == pytest.approx(new), "the old value stands"

    # On disk (the daemon writes its file from its own thread, at once).
    end = time.monotonic() + LIMIT_S
    while True:
        lines = saved_params(rig.params_path)
        if float(lines.get("DH_K1", "nan")) == pytest.approx(new):
            break
        assert time.monotonic() < end, f"DH_K1 not saved: {lines.get('DH_K1')}"
        g.pump(0.05)
    # Every parameter but the read-only state.
    assert set(lines) == {n for _, n, _ in rows} - {"DH_STATE"}

    # Restarted: the value is read back from the file.
    assert rig.stop_daemon() == 0, rig.daemon_log()
    g.daemon_params.clear()
    rig.start_daemon()
    assert fetch_one(g, "DH_K1").param_value == pytest.approx(new)
    print(f"DH_K1 = {new} set by mavparm, saved to {rig.params_path.name}, "
          f"read back after a restart")
