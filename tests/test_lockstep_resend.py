"""The two-process lockstep survives a lost command: the bridge sends its sample again while it
waits (its heartbeat), and the daemon answers that repeat with its last command again, so
neither side waits for ever on the other (a link flap had hung `crawld sim` until its timeout).
The bridge side here is by hand, over a real zenoh session, so the loss can be chosen."""

import threading

from crawld import config
from crawld.robots import NAO
from crawld.daemon.service import Daemon
from crawld.link import protocol
from crawld.link.zsession import open_session

from .conftest import endpoint, sensor_bytes, wait_for

ROBOT = "resend"
KEYS = protocol.keys(ROBOT)


def test_a_lost_command_is_sent_again_when_the_bridge_repeats_its_sample():
    ep = endpoint()
    dsess, bsess = open_session([ep]), open_session([], [ep])
    acks: list[int] = []
    sub = bsess.declare_subscriber(KEYS["command"], lambda smp: acks.append(
        protocol.decode_command(smp.payload.to_bytes(), NAO.n_joints).ack))
    pub = bsess.declare_publisher(KEYS["sensors"])
    d = Daemon(config.Config(), dsess, ROBOT, lockstep=True)
    loop = threading.Thread(target=d.run, daemon=True)
    try:
        loop.start()
        # sample 1 until the daemon's subscriber has it: its first answer, then take that one
        # as lost in a link flap (this bridge does not step on it)
        wait_for(lambda: (pub.put(sensor_bytes(1)), acks)[1], 20, every=0.05, what="a first answer")
        first = len(acks)
        pub.put(sensor_bytes(1))  # the heartbeat: the same sample, same seq
        wait_for(lambda: len(acks) > first, 5, what="the command sent again")
        assert set(acks) == {1} and d.commands_resent >= 1
        assert d.ticker.ticks == 1  # answered again, not ticked again: one period per sample
        pub.put(sensor_bytes(2))  # and the lockstep goes on
        wait_for(lambda: acks[-1] == 2, 5, what="the answer to sample 2")
        assert d.status()["bridge"]["commands_resent"] == d.commands_resent
    finally:
        d.stop.set()
        loop.join(10)
        d.close()
        sub.undeclare()
        bsess.close()
        dsess.close()
