"""DDS the way ROS 2 sees it: Cyclone on loopback, ROS topic names and each topic's QoS.

ROS 2's DDS middlewares name the DDS topic of a ROS topic `/a/b` "rt/a/b" (rt: ROS topic), and
a participant finds the others by SPDP discovery in the domain of ROS_DOMAIN_ID. This machine
(and a robot's) keeps DDS on the loopback interface without multicast: Cyclone then discovers by
unicast, polling the ports of participant indices 0..MaxAutoParticipantIndex on 127.0.0.1, which
needs every participant to take an index (`ParticipantIndex auto`). A CYCLONEDDS_URI in the
environment is the user's own configuration and wins.
"""

from __future__ import annotations

import os
import re

from cyclonedds.core import Policy, Qos
from cyclonedds.domain import Domain, DomainParticipant
from cyclonedds.pub import DataWriter
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic
from cyclonedds.util import duration

# Loopback only, no multicast, unicast discovery of up to 32 participants on this host.
LOOPBACK_XML = (
    '<CycloneDDS xmlns="https://cdds.io/config"><Domain Id="any">'
    "<General><Interfaces><NetworkInterface address=\"127.0.0.1\"/></Interfaces>"
    "<AllowMulticast>false</AllowMulticast></General>"
    "<Discovery><ParticipantIndex>auto</ParticipantIndex>"
    "<MaxAutoParticipantIndex>32</MaxAutoParticipantIndex>"
    '<Peers><Peer address="127.0.0.1"/></Peers></Discovery>'
    "</Domain></CycloneDDS>")

DOMAIN_MAX = 232  # the highest ROS_DOMAIN_ID whose ports fit (7400 + 250·id + offsets)

# ROS 2's QoS profiles (rmw_qos_profile_*), by name. A reliable writer serves best-effort and
# reliable readers alike, so every output is reliable; the inputs ask for what their usual
# publishers offer (teleop_twist_keyboard, nav2, `ros2 topic pub`: reliable, depth 10).
_RELIABLE = Policy.Reliability.Reliable(duration(milliseconds=100))
QOS = {
    "default": Qos(_RELIABLE, Policy.Durability.Volatile, Policy.History.KeepLast(10)),
    # tf2_ros::TransformBroadcaster's: depth 100
    "tf": Qos(_RELIABLE, Policy.Durability.Volatile, Policy.History.KeepLast(100)),
    # robot_state_publisher's /robot_description: latched for late joiners
    "latched": Qos(_RELIABLE, Policy.Durability.TransientLocal, Policy.History.KeepLast(1)),
    # rclcpp's ClockQoS depth 1 (best effort there; reliable here serves it too)
    "clock": Qos(_RELIABLE, Policy.Durability.Volatile, Policy.History.KeepLast(1)),
}


class Ros2Error(ValueError):
    """A bad gateway option (domain, namespace): the message names it and the allowed values."""


def domain_id(value: int | str | None = None) -> int:
    """--domain, else ROS_DOMAIN_ID, else 0 (ROS 2's default)."""
    raw = value if value is not None else os.environ.get("ROS_DOMAIN_ID", "0") or "0"
    try:
        d = int(raw)
    except (TypeError, ValueError):
        raise Ros2Error(f"domain: expected a whole number in 0..{DOMAIN_MAX}, got {raw!r}") from None
    if not 0 <= d <= DOMAIN_MAX:
        raise Ros2Error(f"domain: expected a whole number in 0..{DOMAIN_MAX}, got {d}")
    return d


def namespace(ns: str | None) -> str:
    """'' or 'nao1' or 'lab/nao1' from --namespace (leading / trailing slashes dropped); ROS
    names are letters, digits and underscores, not starting with a digit."""
    ns = (ns or "").strip("/")
    if ns and not all(re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*", p) for p in ns.split("/")):
        raise Ros2Error(f"namespace: expected ROS name tokens (letters, digits, _; not starting "
                        f"with a digit) separated by /, got {ns!r}")
    return ns


def topic_name(ns: str, name: str) -> str:
    """The DDS topic of ROS topic `name` in namespace ns: ('nao1', 'odom') → 'rt/nao1/odom'."""
    return f"rt/{ns}/{name}" if ns else f"rt/{name}"


def frame(ns: str, name: str) -> str:
    """A tf frame in the namespace: ('nao1', 'odom') → 'nao1/odom' (robot_state_publisher's
    frame_prefix 'nao1/' gives the URDF's links the same prefix)."""
    return f"{ns}/{name}" if ns else name


def user_config() -> bool:
    """Whether the user configured Cyclone (CYCLONEDDS_URI): then theirs is used as it is."""
    return bool(os.environ.get("CYCLONEDDS_URI"))


_DOMAINS: dict[int, Domain] = {}


def _loopback_domain(domain: int) -> Domain:
    """The process's Domain entity for `domain` with LOOPBACK_XML (one per id: Cyclone refuses
    a second; kept referenced, since deleting it deletes every participant in it)."""
    if domain not in _DOMAINS:
        _DOMAINS[domain] = Domain(domain, LOOPBACK_XML)
    return _DOMAINS[domain]


class Participant:
    """One DDS participant in `domain` with ROS-named writers and readers."""

    def __init__(self, domain: int, ns: str = ""):
        self.ns = ns
        self._domain = None if user_config() else _loopback_domain(domain)
        self.dp = DomainParticipant(domain)
        self._topics: dict[str, Topic] = {}

    def _topic(self, name: str, kind) -> Topic:
        full = topic_name(self.ns, name)
        if full not in self._topics:
            self._topics[full] = Topic(self.dp, full, kind)
        return self._topics[full]

    def writer(self, name: str, kind, qos: str = "default") -> DataWriter:
        return DataWriter(self.dp, self._topic(name, kind), qos=QOS[qos])

    def reader(self, name: str, kind, listener=None, qos: str = "default") -> DataReader:
        return DataReader(self.dp, self._topic(name, kind), qos=QOS[qos], listener=listener)
