"""A UDP relay between an autopilot and the daemon, run as a process of its own (a thread of
the test process would share its interpreter lock and stall the link whenever the test
computes). It stands for a router on the companion computer (mavlink-router, MAVProxy):

    python relay.py DAEMON_PORT [--autopilot PORT --hello HEX]

It binds three sockets on 127.0.0.1 and prints their ports, `OUTER CONTROL INJECT`, on one
line. The autopilot sends to OUTER, the relay forwards to the daemon at DAEMON_PORT (from one
socket, so to the daemon everything comes from one address) and the daemon's answers back to
the autopilot. A real ArduSub sends to OUTER by itself; an autopilot that waits to be spoken
to (`depthhold-sitl serve` at `--autopilot PORT`) is sent the datagram HEX once a second
until it answers.

On CONTROL, `stall 1` drops what the autopilot sends (a telemetry stall; the daemon's commands
still get through), `stall 0` ends it; each is answered with `ok DROPPED`, the datagrams dropped
so far. What arrives on INJECT goes to the daemon as if from the autopilot: a second program
behind the same router."""

import argparse
import select
import socket
import time


def main():
    args = argparse.ArgumentParser()
    args.add_argument("daemon_port", type=int)
    args.add_argument("--autopilot", type=int)
    args.add_argument("--hello", default="")
    args = args.parse_args()
    daemon = ("127.0.0.1", args.daemon_port)
    sockets = []
    for _ in range(4):
        s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        s.bind(("127.0.0.1", 0))
        sockets.append(s)
    outer, inner, control, inject = sockets
    print(outer.getsockname()[1], control.getsockname()[1], inject.getsockname()[1],
          flush=True)
    autopilot = ("127.0.0.1", args.autopilot) if args.autopilot else None
    hello = bytes.fromhex(args.hello)
    heard, next_hello = False, 0.0
    stalled, dropped = False, 0
    while True:
        if hello and not heard and time.monotonic() >= next_hello:
            outer.sendto(hello, autopilot)
            next_hello = time.monotonic() + 1.0
        ready, _, _ = select.select(sockets, [], [], 0.2)
        for s in ready:
            try:
                data, src = s.recvfrom(65536)
            except OSError:
                continue
            if s is outer:
                autopilot, heard = src, True
                if stalled:
                    dropped += 1
                else:
                    inner.sendto(data, daemon)
            elif s is inner:
                if autopilot is not None:
                    outer.sendto(data, autopilot)
            elif s is inject:
                inner.sendto(data, daemon)
            else:
                words = data.decode(errors="replace").split()
                if words[:1] == ["stall"] and len(words) == 2:
                    stalled = words[1] == "1"
                control.sendto(f"ok {dropped}".encode(), src)


if __name__ == "__main__":
    main()
