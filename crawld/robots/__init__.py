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
from crawld.core.gaits import LIMBS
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
    # sign of each map_index joint against NAO's convention, in which crawld.core.extended's
    # map is written (README "Conventions"): +1 the same sense as NAO's, −1 the opposite
    # (iCub: a higher hip pitch moves the knee forward). None: all +1
    role_sign: np.ndarray | None = None
    base_link: str = "torso"  # the URDF link the simulated worlds float (the IMU's body)
    imu_offset: tuple[float, float, float] = (0.0, 0.0, 0.0)  # accelerometer in base_link, m
    imu_frame: str = ""  # the real robot's IMU it stands for (documentation)
    # why `start` from lying prone is refused when the robot has no get-up (getup empty)
    no_getup: str = ""
    # Where it touches the floor when it crawls, for odometry (crawld.core.odometry): from a
    # joint vector, the (k, 4, 4) torso-frame poses of k contact spheres (origin the sphere's
    # centre, rotation the link's), optionally into a preallocated `out`; their names
    # (crawld.link.protocol CONTACT_BITS: the sample's contact flag of each), the CPG cell
    # (crawld.core.gaits.LIMBS) whose stance plants each, and their radii, m. None: no odometry.
    contact_points: Callable[..., np.ndarray] | None = None
    contact_names: tuple[str, ...] = ()
    contact_cells: tuple[str, ...] = ()
    contact_radii: tuple[float, ...] = ()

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
        if self.role_sign is None:
            object.__setattr__(self, "role_sign", np.ones(2 * len(ROLES)))
        if np.shape(self.role_sign) != (2 * len(ROLES),) or not np.all(
                np.abs(self.role_sign) == 1):
            raise ValueError(f"robot {self.name}: role_sign must hold {2 * len(ROLES)} signs "
                             "(+1 or -1), one per map_index joint")
        if not self.getup and not self.no_getup:
            raise ValueError(f"robot {self.name}: without getup keyframes, no_getup must say "
                             "why `start` from lying prone is refused")
        for seq in ("rest", "getup"):  # played by `rest` and `start`: whole-body
            frames = getattr(self, seq)
            if seq == "getup" and not frames:
                continue
            if not frames or any(f[1] is not None and np.shape(f[1]) != (n,) or not f[2] > 0
                                 for f in frames):
                raise ValueError(f"robot {self.name}: {seq} needs keyframes (label, posture of "
                                 f"{n} joints or None, weight > 0)")
        if self.contact_points is not None:
            k = len(self.contact_names)
            if not k or len(self.contact_cells) != k or len(self.contact_radii) != k or \
                    any(c not in LIMBS for c in self.contact_cells):
                raise ValueError(f"robot {self.name}: contact_points needs contact_names, "
                                 f"contact_cells (of {', '.join(LIMBS)}) and contact_radii, "
                                 f"one per contact")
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


NAO_ONLY_BRIDGES = {"naoqi": "NAOqi", "lola": "LoLA"}  # bridge kind → the robot API it speaks


def refuse_bridge(model: str, bridge: str) -> str:
    """'' when `bridge` can drive robot.model `model`, else why not (for a config error)."""
    if model == "nao" or bridge not in NAO_ONLY_BRIDGES:
        return ""
    return (f"robot.model = {model!r}: the {bridge} bridge drives the NAO only (its joints, its "
            f"{NAO_ONLY_BRIDGES[bridge]} API); use robot.model = nao, or bridge sim|mujoco for a "
            f"simulated {model} (docs/icub.md says what a real iCub's bridge needs)")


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
