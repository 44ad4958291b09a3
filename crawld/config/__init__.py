"""Typed configuration: pydantic v2 models, TOML files, ``--set section.key=value`` overrides.

Defaults work with no file at all; ``config/default.toml`` restates them with the paper's
equation for each. Validation errors name the TOML key, the bad value and the allowed range.
"""

from __future__ import annotations

import tomllib
from pathlib import Path

from pydantic import BaseModel, ValidationError

from crawld.config.links import BridgeConfig, LolaConfig, NaoqiConfig, SimConfig  # noqa: F401
from crawld.config.sections import (  # noqa: F401  (the sections are crawld.config's names)
    CommandConfig, CpgConfig, DaemonConfig, ExtendedConfig, FeedbackConfig, GripConfig,
    ImuConfig, LoopConfig, ProtectConfig, RobotConfig, Ros2Config, SafetyConfig, TelemetryConfig,
    TurnConfig, ZenohConfig, _Section, robot_defaults, robot_models)


class Config(_Section):
    robot: RobotConfig = RobotConfig()
    cpg: CpgConfig = CpgConfig()
    feedback: FeedbackConfig = FeedbackConfig()
    extended: ExtendedConfig = ExtendedConfig()
    grip: GripConfig = GripConfig()
    turn: TurnConfig = TurnConfig()
    imu: ImuConfig = ImuConfig()
    commands: CommandConfig = CommandConfig()
    loop: LoopConfig = LoopConfig()
    daemon: DaemonConfig = DaemonConfig()
    safety: SafetyConfig = SafetyConfig()
    bridge: BridgeConfig = BridgeConfig()
    sim: SimConfig = SimConfig()
    naoqi: NaoqiConfig = NaoqiConfig()
    lola: LolaConfig = LolaConfig()
    zenoh: ZenohConfig = ZenohConfig()
    telemetry: TelemetryConfig = TelemetryConfig()
    ros2: Ros2Config = Ros2Config()
    protect: ProtectConfig = ProtectConfig()


class ConfigError(ValueError):
    """Every problem of a config, one line each: key, bad value, allowed range."""

    def __init__(self, problems: list[str]):
        self.problems = problems
        super().__init__("\n".join(problems))


def _ranges(model: type[BaseModel], path: tuple) -> str:
    """'allowed: 0 < x <= 1000' for the field at path, from its declared constraints."""
    for part in path[:-1]:
        f = model.model_fields.get(part)
        if f is None or not isinstance(f.annotation, type) or not issubclass(f.annotation, BaseModel):
            return ""
        model = f.annotation
    field = model.model_fields.get(path[-1]) if path else None
    if field is None:
        return ""
    bounds = []
    for m in field.metadata:
        for attr, sym in (("gt", ">"), ("ge", ">="), ("lt", "<"), ("le", "<=")):
            v = getattr(m, attr, None)
            if v is not None:
                bounds.append(f"{sym} {v}")
    return f" (allowed: {' and '.join(bounds)})" if bounds else ""


def _explain(err: ValidationError) -> list[str]:
    out = []
    for e in err.errors():
        key = ".".join(str(p) for p in e["loc"])
        val = e.get("input")
        rng = _ranges(Config, tuple(e["loc"]))
        shown = "" if isinstance(val, dict) else f" = {val!r}"
        out.append(f"{key or '<root>'}{shown}: {e['msg']}{rng}")
    return out


def parse_value(text: str):
    """A --set value read as TOML (numbers, booleans, arrays, quoted strings), else a string."""
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text


def apply_set(data: dict, assignment: str) -> None:
    """Apply one ``section.key=value`` override into a nested dict (in place)."""
    if "=" not in assignment:
        raise ConfigError([f"--set {assignment!r}: expected section.key=value"])
    key, _, text = assignment.partition("=")
    parts = key.strip().split(".")
    if len(parts) < 2 or not all(parts):
        raise ConfigError([f"--set {key!r}: expected section.key=value"])
    node = data
    for p in parts[:-1]:
        node = node.setdefault(p, {})
        if not isinstance(node, dict):
            raise ConfigError([f"--set {key!r}: {p} is not a section"])
    node[parts[-1]] = parse_value(text.strip())


def layered(base: dict, top: dict) -> dict:
    """base with top's keys laid over it, section by section (top wins)."""
    out = dict(base)
    for k, v in top.items():
        out[k] = layered(out[k], v) if isinstance(v, dict) and isinstance(out.get(k), dict) else v
    return out


def load(path: str | Path | None = None, sets: list[str] | tuple = ()) -> Config:
    """Effective config: defaults ← the robot model's own (robot.model's defaults.toml, as
    the file and --set choose the model) ← TOML file ← --set overrides. Raises ConfigError."""
    data: dict = {}
    if path:
        try:
            data = tomllib.loads(Path(path).read_text())
        except FileNotFoundError:
            raise ConfigError([f"{path}: no such file"]) from None
        except tomllib.TOMLDecodeError as e:
            raise ConfigError([f"{path}: not valid TOML: {e}"]) from None
    for s in sets:
        apply_set(data, s)
    return from_data(data)


def from_data(data: dict) -> Config:
    """A config from a file's and --set's nested dict: the robot model's defaults.toml laid
    under it, as `load` does (every config a run uses is built here: `crawld tune`'s trials
    too, or an iCub trial runs without the iCub's own defaults). Raises ConfigError."""
    model = data.get("robot", {}).get("model", "nao") if isinstance(data.get("robot"), dict) else "nao"
    if isinstance(model, str) and model in robot_models():
        data = layered(robot_defaults(model), data)
    try:
        return Config.model_validate(data)
    except ValidationError as e:
        raise ConfigError(_explain(e)) from None


def to_toml(cfg: Config) -> str:
    """The effective config as TOML (what `crawld config show` prints)."""
    import tomli_w

    return tomli_w.dumps(cfg.model_dump(exclude_none=True))  # TOML has no null: unset is None
