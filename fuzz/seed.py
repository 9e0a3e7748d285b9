#!/usr/bin/env python3
"""Seed the fuzz corpora (fuzz/corpus/TARGET/) from real traffic and the project's own files.

    python3 fuzz/seed.py [TLOG ...]

- datagram: the MAVLink frames of the given .tlog files (the daemon's own logs and MAVProxy's
  from the pytest suite, e.g. /tmp/pytest-of-$USER/pytest-*/*/rig0/logs/*.tlog), grouped one to
  four frames a datagram as the autopilot and a GCS send them, deduplicated by message kind mix.
- param_messages: requests in the harness's 22-byte encoding (kind, name selector, 16 name
  bytes, f32 value) for every parameter index, with in-range, boundary and non-finite values.
- parm_file: params/*.parm.
- scenario: sitl/scenarios/*.toml (their parameter files by absolute path).
- json_packets: the servo packets a real ArduSub sent (sitl/tests/data/ardusub-json-capture.json),
  each length-prefixed, in runs as they arrived.
Only the standard library; rerunning rewrites the seed files it owns (seed-*).
"""
import json
import pathlib
import struct
import sys

ROOT = pathlib.Path(__file__).resolve().parent.parent
CORPUS = ROOT / "fuzz" / "corpus"


def out(target, name, data):
    d = CORPUS / target
    d.mkdir(parents=True, exist_ok=True)
    (d / f"seed-{name}").write_bytes(data)


def tlog_frames(path):
    """Frames of a .tlog: each an 8-byte big-endian microsecond stamp, then one frame."""
    b = path.read_bytes()
    i = 0
    while i + 8 < len(b):
        i += 8
        stx = b[i]
        if stx == 0xFD and i + 10 <= len(b):
            n = 12 + b[i + 1] + (13 if b[i + 2] & 1 else 0)
            msgid = b[i + 7] | b[i + 8] << 8 | b[i + 9] << 16
        elif stx == 0xFE and i + 6 <= len(b):
            n = 8 + b[i + 1]
            msgid = b[i + 5]
        else:
            return
        yield msgid, b[i : i + n]
        i += n


def datagrams(tlogs):
    seen = set()
    count = 0
    for path in tlogs:
        frames = list(tlog_frames(pathlib.Path(path)))
        k = 0
        size = 1
        while k < len(frames):
            group = frames[k : k + size]
            k += size
            size = size % 4 + 1
            kinds = tuple(sorted({m for m, _ in group}))
            if kinds in seen and count > 20:
                continue
            seen.add(kinds)
            out("datagram", f"{count:04}", b"".join(f for _, f in group))
            count += 1
    return count


def param_requests():
    n = 0
    values = [0.0, 1.0, -1.0, 0.5, 10.0, 100.0, 1e9, -1e9, float("nan"), float("inf"), 1e-40]
    for index in range(128):
        chunk = b""
        for kind, value in zip((0, 1, 2, 0x10, 0x20 | 1, 0), values[index % 6 : index % 6 + 6]):
            chunk += bytes([kind, index]) + b"\0" * 16 + struct.pack("<f", value)
        out("param_messages", f"{n:04}", chunk)
        n += 1
    raw = bytes([0, 0x80]) + b"DH_K1".ljust(16, b"\0") + struct.pack("<f", 2.0)
    out("param_messages", f"{n:04}", raw)
    return n + 1


def parm_files():
    files = sorted((ROOT / "params").glob("*.parm"))
    for p in files:
        out("parm_file", p.stem, p.read_bytes())
    return len(files)


def scenarios():
    files = sorted((ROOT / "sitl" / "scenarios").glob("*.toml"))
    for p in files:
        text = p.read_text().replace('"../../params/', f'"{ROOT}/params/')
        out("scenario", p.stem, text.encode())
    return len(files)


def json_packets():
    capture = json.loads((ROOT / "sitl" / "tests" / "data" / "ardusub-json-capture.json").read_text())
    packets = [bytes.fromhex(r["in_hex"]) for r in capture["records"]]
    n = 0
    for start in range(0, len(packets), 8):
        run = packets[start : start + 8]
        out("json_packets", f"{n:04}", b"".join(bytes([len(p)]) + p for p in run))
        n += 1
    return n


if __name__ == "__main__":
    counts = {
        "datagram": datagrams(sys.argv[1:]),
        "param_messages": param_requests(),
        "parm_file": parm_files(),
        "scenario": scenarios(),
        "json_packets": json_packets(),
    }
    for target, n in counts.items():
        print(f"{target}: {n} seeds")
