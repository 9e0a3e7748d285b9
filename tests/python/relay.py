"""A UDP relay for the real-ArduSub rig, run as a process of its own (a thread of the test
process would share its interpreter lock and stall the link whenever the test computes).

    python relay.py DAEMON_PORT

It binds two sockets on 127.0.0.1 and prints their ports, `OUTER CONTROL`, on one line:
ArduSub sends to OUTER, the relay forwards to the daemon at DAEMON_PORT and the daemon's
answers back to ArduSub. On CONTROL, `stall 1` drops what ArduSub sends (a telemetry stall;
the daemon's commands still get through), `stall 0` ends it; each is answered with
`ok DROPPED`, the datagrams dropped so far."""

import select
import socket
import sys


def main():
    daemon = ("127.0.0.1", int(sys.argv[1]))
    sockets = []
    for _ in range(3):
        s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        s.bind(("127.0.0.1", 0))
        sockets.append(s)
    outer, inner, control = sockets
    print(outer.getsockname()[1], control.getsockname()[1], flush=True)
    autopilot, stalled, dropped = None, False, 0
    while True:
        ready, _, _ = select.select(sockets, [], [])
        for s in ready:
            try:
                data, src = s.recvfrom(65536)
            except OSError:
                continue
            if s is outer:
                autopilot = src
                if stalled:
                    dropped += 1
                else:
                    inner.sendto(data, daemon)
            elif s is inner:
                if autopilot is not None:
                    outer.sendto(data, autopilot)
            else:
                words = data.decode(errors="replace").split()
                if words[:1] == ["stall"] and len(words) == 2:
                    stalled = words[1] == "1"
                control.sendto(f"ok {dropped}".encode(), src)


if __name__ == "__main__":
    main()
