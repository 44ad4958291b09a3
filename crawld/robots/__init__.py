"""The robot seam: what the core, the daemon, telemetry and the bridges know of a robot.

A robot is one folder here (crawld/robots/nao/) whose package defines ROBOT, a `Robot`: its
joints in order with their limits, the map from the four CPG cells to its joints, its postures
and its model. Everything outside the folder reaches the robot through `get(name)` and the
object it returns, never by importing the folder's modules; tests/test_layout.py holds the
tree to that. Adding a robot is adding a folder (tests/data/robots/mini is a small second one).
"""

from __future__ import annotations

import importlib
import importlib.util
import re
from collections.abc import Callable
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path

import numpy as np

from crawld.core.extended import ROLES
from crawld.core.keyframes import Keyframe


@dataclass(frozen=True, eq=False)
class Robot:
    """One robot: joint vectors are in `names` order ("body order") everywhere in crawld."""

    name: str
    names: tuple[str, ...]
    lower: np.ndarray  # rad
    upper: np.ndarray  # rad
    velocity: np.ndarray  # max |q̇|, rad/s
    effort: np.ndarray  # max torque, N·m
    mirror: np.ndarray  # sign relating each joint to its left counterpart (roll/yaw flip)
    main_joint: dict[str, str]  # CPG cell (crawld.core.gaits.LIMBS) → the pitch joint it drives
    map_index: np.ndarray  # int64 (2·len(ROLES),): L, R body index of each of ROLES
    crawl_posture: np.ndarray  # what the CPG oscillates around (§III-A)
    rest: tuple[Keyframe, ...]  # lying down from the crawl posture (`rest`)
    getup: tuple[Keyframe, ...]  # from lying prone back to the crawl posture (`start`)
    urdf: str = ""  # path of its model
    mass_kg: float = 0.0
    # (height, pitch) of the torso that puts the robot on hands and knees on the plane from a
    # joint vector: where the simulated worlds spawn it (None: a robot with no simulation)
    spawn_pose: Callable[[np.ndarray], tuple[float, float]] | None = None

    def __post_init__(self):
        """A robot folder's tables are checked once, when it loads: a wrong one names itself."""
        n = len(self.names)
        for f in ("lower", "upper", "velocity", "effort", "mirror", "crawl_posture"):
            if np.shape(getattr(self, f)) != (n,):
                raise ValueError(f"robot {self.name}: {f} has shape {np.shape(getattr(self, f))}, "
                                 f"expected ({n},), one per joint")
        if not np.all(self.lower < self.upper) or not np.all(self.velocity > 0):
            raise ValueError(f"robot {self.name}: every joint needs lower < upper and velocity > 0")
        m = np.asarray(self.map_index)
        if m.shape != (2 * len(ROLES),) or m.min() < 0 or m.max() >= n:
            raise ValueError(f"robot {self.name}: map_index must hold {2 * len(ROLES)} joint "
                             f"indices in 0..{n - 1} (L, R of each of {', '.join(ROLES)})")
        if not np.all((self.crawl_posture >= self.lower) & (self.crawl_posture <= self.upper)):
            raise ValueError(f"robot {self.name}: the crawl posture lies outside the joint range")
        for seq in ("rest", "getup"):  # played by `rest` and `start`: never empty, whole-body
            frames = getattr(self, seq)
            if not frames or any(f[1] is not None and np.shape(f[1]) != (n,) or not f[2] > 0
                                 for f in frames):
                raise ValueError(f"robot {self.name}: {seq} needs keyframes (label, posture of "
                                 f"{n} joints or None, weight > 0)")
        if self.rest[-1][1] is None:
            raise ValueError(f"robot {self.name}: rest must end in a posture (lying prone)")

    @cached_property
    def n_joints(self) -> int:
        return len(self.names)

    @cached_property
    def index(self) -> dict[str, int]:
        return {n: i for i, n in enumerate(self.names)}

    def crawl(self) -> np.ndarray:
        """The crawl posture, a copy the caller may change."""
        return self.crawl_posture.copy()

    def prone(self) -> np.ndarray:
        """Lying on the belly: the last keyframe of `rest`."""
        return self.rest[-1][1].copy()

    def clip(self, q: np.ndarray) -> np.ndarray:
        """q clipped into the joint range (minimum/maximum: NaN stays NaN)."""
        return np.minimum(np.maximum(q, self.lower), self.upper)

    def vector(self, values: dict[str, float], default: float = 0.0) -> np.ndarray:
        """Body-order vector from {joint name: value}; an unknown name is a KeyError."""
        return vector(self.names, values, default)


def vector(names: tuple[str, ...], values: dict[str, float], default: float = 0.0) -> np.ndarray:
    """Vector in `names` order from {joint name: value} (for a robot folder building its
    postures before its Robot exists); an unknown name is a KeyError."""
    q = np.full(len(names), default, dtype=float)
    index = {n: i for i, n in enumerate(names)}
    for n, v in values.items():
        q[index[n]] = v
    return q


def map_index(names: tuple[str, ...]) -> np.ndarray:
    """`Robot.map_index` of a robot whose joints are named side + role (LShoulderPitch …)."""
    i = {n: k for k, n in enumerate(names)}
    return np.array([i[s + r] for r in ROLES for s in "LR"], dtype=np.int64)


HERE = Path(__file__).parent


def available() -> list[str]:
    """The robot folders shipped with crawld."""
    return sorted(p.name for p in HERE.iterdir() if (p / "__init__.py").is_file())


def get(name: str = "nao") -> Robot:
    """The robot of folder crawld/robots/<name>/."""
    if not re.fullmatch(r"[a-z][a-z0-9_]*", name) or name not in available():
        raise ValueError(f"robot model {name!r}: allowed: {', '.join(available())}")
    return importlib.import_module(f"{__name__}.{name}").ROBOT


def load(folder: str | Path) -> Robot:
    """The robot of a folder outside crawld (a package whose __init__.py defines ROBOT), e.g. a
    robot being brought up, or the tests' small second robot (tests/data/robots/mini)."""
    folder = Path(folder)
    init = folder / "__init__.py"
    if not init.is_file():
        raise ValueError(f"robot folder {folder}: no __init__.py defining ROBOT")
    spec = importlib.util.spec_from_file_location(f"crawld_robot_{folder.name}", init,
                                                  submodule_search_locations=[str(folder)])
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    robot = getattr(module, "ROBOT", None)
    if not isinstance(robot, Robot):
        raise ValueError(f"robot folder {folder}: ROBOT is not a crawld.robots.Robot")
    return robot


def __getattr__(name: str):
    # `from crawld.robots import NAO`: the default robot, for what only exists for the NAO (its
    # bridges, virtual robots and benches); loaded on first use (its folder imports this module)
    if name == "NAO":
        return get("nao")
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
