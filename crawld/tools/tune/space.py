"""What `crawld tune` searches and where: `--param KEY=LO:HI` ranges checked against the config
schema, `--floor KEY=V` conditions, `--seeds`, and the config overlays a trial runs and
`best.toml` keeps. Pure: no Optuna, no physics."""

from __future__ import annotations

import math
import tomllib
import types
import typing
from dataclasses import dataclass
from pathlib import Path

from pydantic import BaseModel

from crawld import config as cfgmod
from crawld.config import Config


@dataclass(frozen=True)
class Param:
    """One searched config key: its range and whether the schema field is an integer."""

    key: str
    lo: float
    hi: float
    integer: bool


def _field(key: str):
    """The pydantic field behind a dotted config key, or ValueError naming the key and what the
    section next to it holds."""
    parts = key.split(".")
    model: type[BaseModel] = Config
    for i, part in enumerate(parts):
        fields = model.model_fields
        if part not in fields:
            where = ".".join(parts[:i]) or "the config"
            names = ", ".join(fields)
            raise ValueError(f"--param {key}: no such config key ({where} has: {names})")
        f = fields[part]
        sub = f.annotation
        if i < len(parts) - 1:
            if not (isinstance(sub, type) and issubclass(sub, BaseModel)):
                raise ValueError(f"--param {key}: {'.'.join(parts[:i + 1])} is not a section")
            model = sub
        elif isinstance(sub, type) and issubclass(sub, BaseModel):
            raise ValueError(f"--param {key}: a section, not a key (give one of its keys: "
                             f"{', '.join(sub.model_fields)})")
    return f


def _unset_key(f) -> str | None:
    """The key an optional field's None stands for (its schema's "unset"), or None."""
    extra = f.json_schema_extra
    return extra.get("unset") if isinstance(extra, dict) else None


def bounds(key: str) -> tuple[type, float, float, bool, bool]:
    """(type, lower, upper, lower open, upper open) of a numeric config key, read from the
    schema's declared constraints (gt/ge/lt/le); ValueError for an unknown or non-numeric key."""
    f = _field(key)
    kind = f.annotation
    # an optional number whose unset value is another key's (`"unset": "sim.friction"` in the
    # schema, as sim.bullet_friction) is searched as its number: a trial always sets it, and
    # trial 0 starts from the key it falls back to
    if typing.get_origin(kind) in (typing.Union, types.UnionType) and _unset_key(f):
        args = [a for a in typing.get_args(kind) if a is not type(None)]
        kind = args[0] if len(args) == 1 else kind
    if kind not in (float, int):  # bool is its own annotation; other unions and lists are not
        raise ValueError(f"--param {key}: not a number in the config schema "
                         f"({getattr(kind, '__name__', kind)}); only int and float keys are searched")
    lo, hi, lo_open, hi_open = -math.inf, math.inf, True, True
    for m in f.metadata:
        for attr, is_lo, is_open in (("gt", True, True), ("ge", True, False),
                                     ("lt", False, True), ("le", False, False)):
            v = getattr(m, attr, None)
            if v is None:
                continue
            if is_lo:
                lo, lo_open = float(v), is_open
            else:
                hi, hi_open = float(v), is_open
    return kind, lo, hi, lo_open, hi_open


def allowed(key: str) -> str:
    """The schema's range of a key, as the refusal says it: '0 < cpg.omega_stance <= 200'."""
    kind, lo, hi, lo_open, hi_open = bounds(key)
    left = "" if lo == -math.inf else f"{lo:g} {'<' if lo_open else '<='} "
    right = "" if hi == math.inf else f" {'<' if hi_open else '<='} {hi:g}"
    what = " (integer)" if kind is int else ""
    return f"{left}{key}{right}{what}"


def parse_param(text: str) -> Param:
    """'cpg.omega_stance=4:7' → Param; ValueError naming the key and its allowed range when the
    key is unknown or the range is empty, not finite or reaches outside the schema's."""
    key, eq, rng = text.partition("=")
    key = key.strip()
    if not eq or not key:
        raise ValueError(f"--param {text!r}: expected KEY=LO:HI, e.g. cpg.omega_stance=4:7")
    kind, lo, hi, lo_open, hi_open = bounds(key)
    try:
        a, b = (float(v) for v in rng.split(":"))
    except ValueError:
        raise ValueError(f"--param {text!r}: expected KEY=LO:HI with two numbers; "
                         f"allowed: {allowed(key)}") from None
    if kind is int and not (a.is_integer() and b.is_integer()):
        raise ValueError(f"--param {text!r}: {key} is an integer, LO and HI must be whole; "
                         f"allowed: {allowed(key)}")
    inside = (math.isfinite(a) and math.isfinite(b) and a < b
              and (a > lo if lo_open else a >= lo) and (b < hi if hi_open else b <= hi))
    if not inside:
        raise ValueError(f"--param {text!r}: LO < HI within the schema's range; "
                         f"allowed: {allowed(key)}")
    return Param(key, a, b, kind is int)


def parse_params(texts: list[str]) -> list[Param]:
    params = [parse_param(t) for t in texts]
    keys = [p.key for p in params]
    dup = sorted({k for k in keys if keys.count(k) > 1})
    if dup:
        raise ValueError(f"--param {dup[0]}: given twice; allowed: one range per key")
    if not params:
        raise ValueError("--param: allowed: at least one KEY=LO:HI")
    return params


def parse_seeds(text: str) -> list[int]:
    try:
        seeds = [int(v) for v in text.split(",") if v.strip()]
    except ValueError:
        seeds = []
    if not seeds or any(not 0 <= s < 2**31 for s in seeds) or len(set(seeds)) != len(seeds):
        raise ValueError(f"--seeds {text!r}: allowed: distinct comma-separated integers in "
                         f"[0, {2**31 - 1}]")
    return seeds


def base_data(config_file: str | None, sets: list[str]) -> dict:
    """The raw overlay the tune was started with (--config file, then --set), as nested dicts:
    what every trial starts from and what best.toml restates beside the tuned keys."""
    data: dict = {}
    if config_file:
        data = tomllib.loads(Path(config_file).read_text())  # cli loaded it once already
    for s in sets:
        cfgmod.apply_set(data, s)
    return data


def overlay(base: dict, values: dict[str, float], floor: tuple[str, ...] = ()) -> dict:
    """base ← the trial's values ← a floor's overrides, as a fresh nested dict."""
    import copy

    data = copy.deepcopy(base)
    for key, v in values.items():
        cfgmod.apply_set(data, f"{key}={v!r}")  # repr: TOML reads a Python float back exactly
    for s in floor:
        cfgmod.apply_set(data, s)
    return data


def build(base: dict, values: dict[str, float], floor: tuple[str, ...] = ()) -> Config:
    """The config of one run, the robot model's defaults under it as `crawld sim --config`
    lays them; ConfigError (naming the key) when the schema refuses it."""
    return cfgmod.from_data(overlay(base, values, floor))


def current(cfg: Config, params: list[Param]) -> dict[str, float]:
    """The values the config in effect gives the searched keys (trial 0)."""
    return {p.key: _value(cfg, p.key) for p in params}


def outside(params: list[Param], values: dict[str, float]) -> list[str]:
    """Each searched key whose value in effect (trial 0's) lies outside its --param range, said
    for people: the baseline runs it anyway, and may then be the best of the study."""
    return [f"{p.key} = {values[p.key]:g} is outside --param {p.key}={p.lo:g}:{p.hi:g}"
            for p in params if not p.lo <= values[p.key] <= p.hi]


def _value(cfg: Config, key: str):
    """A key's value in effect; an unset optional one is the value of the key it stands for."""
    node = cfg
    for part in key.split("."):
        node = getattr(node, part)
    return _value(cfg, _unset_key(_field(key))) if node is None else node


def parse_floors(texts: list[str], base: dict) -> list[tuple[str, ...]]:
    """Each --floor KEY=V is one floor every trial also runs on; none: the config's own floor.
    Checked against the schema now (ConfigError naming the key), not in the first trial."""
    floors = [(t.strip(),) for t in texts]
    for f in floors:
        try:
            build(base, {}, f)
        except cfgmod.ConfigError as e:
            raise ValueError(f"--floor {f[0]}: {e}") from None
    return floors or [()]


def best_toml(base: dict, values: dict[str, float], header: list[str]) -> str:
    """best.toml: the tune's own overlay plus the best values, loadable with --config."""
    import tomli_w

    lines = "".join(f"# {h}\n" for h in header)
    return lines + tomli_w.dumps(overlay(base, values))
