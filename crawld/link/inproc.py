"""The daemon ↔ bridge link within one process: the lockstep pairing of the zenoh link without
a socket, for runs that need only physics and the controller (`crawld sim --link inproc`,
sweeps, tuning, the gait tests).

The same messages cross it as cross zenoh: the bridge's sensor sample is encoded
(protocol.encode_sensor) and the daemon decodes it; the daemon's command bytes
(protocol.CommandWriter) are decoded here for the bridge. Nothing is shared but those bytes,
so a run gives what the two-process lockstep gives for the same seed.

One thread drives both ends: the daemon's lockstep loop asks `next_sample()`, which hands the
last command to the bridge (`answer`: one control period of physics, then `publish`) and returns
the sample that answers it. The bridge's zenoh queries (sim reset, push) and status have no
counterpart here.
"""

from __future__ import annotations

import time
from typing import Callable

from crawld.link import protocol


class InprocLink:
    """Both ends of the link. The daemon's end: `put` (its command publisher) and
    `next_sample`. The bridge's end: what SimBridge uses of bridges.common.BridgeServer
    (`keys`, `seq`, `publish`, `queryable`) and `answer`, the bridge's handler of a command."""

    def __init__(self, robot: str, n_joints: int):
        self.keys, self.n_joints = protocol.keys(robot), n_joints
        self.seq = 0  # the last sample's, as BridgeServer.seq
        self.answer: Callable[[protocol.Command], None] | None = None
        self._sample: bytes | None = None
        self._command: bytes | None = None
        self.commands = 0  # commands handed to the bridge

    # --- the daemon's end -----------------------------------------------------------------
    def put(self, buf: bytes) -> None:
        """The daemon's command: kept until the daemon asks for the next sample."""
        self._command = buf

    def next_sample(self) -> bytes | None:
        """The bridge answers the daemon's last command (if one came since the last sample) and
        its new sample's bytes are returned; the last sample again when no command came."""
        buf, self._command = self._command, None
        if buf is not None:
            if self.answer is None:
                raise RuntimeError("in-process link: no bridge attached")
            self.commands += 1
            self.answer(protocol.decode_command(buf, self.n_joints))
        return self._sample

    # --- the bridge's end -----------------------------------------------------------------
    def publish(self, sensor: protocol.Sensor) -> None:
        """Stamp (next seq, monotonic time) and send a sample, as BridgeServer.publish does."""
        self.seq += 1
        sensor.seq = self.seq
        sensor.stamp_ns = time.monotonic_ns()
        self._sample = protocol.encode_sensor(sensor)

    def queryable(self, key: str, handler) -> None:
        """Zenoh queries (sim reset, push) do not reach an in-process bridge: none to declare."""
