"""Inside the sandbox (CTest label "vcan"): LCM's UDP multicast transport delivers a message to its own sender.

Run with the project's venv Python (it has the lcm module). The port is specific to this test so that other
LCM users on the machine cannot cross-talk with it.
"""

import select
import sys

import lcm

URL = "udpm://239.255.76.67:7699?ttl=0"
CHANNEL = "SANDBOX_SELFTEST"
PAYLOAD = bytes(range(256)) + b"tank-hil"
# Total time to wait for the message, s; it is re-sent every POLL_S in case the first one was lost.
DEADLINE_S = 5.0
POLL_S = 0.2


def main() -> int:
    bus = lcm.LCM(URL)
    received: list[bytes] = []
    bus.subscribe(CHANNEL, lambda _channel, data: received.append(data))
    waited_s = 0.0
    while not received and waited_s < DEADLINE_S:
        bus.publish(CHANNEL, PAYLOAD)
        readable, _, _ = select.select([bus.fileno()], [], [], POLL_S)
        if readable:
            bus.handle()
        waited_s += POLL_S
    if not received:
        print(f"FAILED: no message on {CHANNEL} via {URL} within {DEADLINE_S} s", file=sys.stderr)
        return 1
    if received[0] != PAYLOAD:
        print(f"FAILED: received {received[0]!r}, expected {PAYLOAD!r}", file=sys.stderr)
        return 1
    print(f"passed: {len(PAYLOAD)} bytes via {URL}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
