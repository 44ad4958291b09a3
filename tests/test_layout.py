"""The tree shows the architecture, and this test holds it to it: it reads every import in
crawld/ and bridges/ (function-local ones too) and fails on one that crosses a seam."""

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
# area → the areas it may import from (its own always); see README "Pieces"
ALLOWED = {
    "core": {"config"},  # the paper's maths: no robot, no I/O, no daemon
    "robots": {"core", "config"},  # the robot seam and one folder per robot
    "link": {"config"},  # wire format and zenoh sessions
    "daemon": {"core", "robots", "link", "telemetry", "config", "rt"},
    "telemetry": {"core", "robots", "link", "config"},
    "tools": {"core", "robots", "link", "daemon", "telemetry", "config", "rt", "bridges"},
    "ros2": {"robots", "link", "config"},  # the ROS 2 gateway: a client of the daemon's keys
    "bridges": {"core", "robots", "link", "config", "rt"},
    "config": set(),  # robot.model is checked against the robot folders' names, not imports
    "rt": set(),  # the process's real-time set-up, the daemon's and the bridges'
    "__main__": {"tools"},
    "crawld": set(),
}


ROBOT_FOLDERS = sorted(p.name for p in (ROOT / "crawld" / "robots").iterdir()
                       if (p / "__init__.py").is_file())


def module_of(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def area(module: str) -> str:
    parts = module.split(".")
    if parts[0] == "bridges":
        return "bridges"
    return parts[1] if len(parts) > 1 else "crawld"


def imports() -> list[tuple[str, str, int]]:
    """(importing module, imported name, line) of every crawld / bridges import."""
    out = []
    for path in sorted([*ROOT.joinpath("crawld").rglob("*.py"), *ROOT.joinpath("bridges").rglob("*.py")]):
        mod = module_of(path)
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.ImportFrom):
                base = node.module or ""
                if node.level:  # relative: resolved against the importing package
                    pkg = mod.split(".") if path.name == "__init__.py" else mod.split(".")[:-1]
                    base = ".".join(pkg[: len(pkg) - node.level + 1] + ([base] if base else []))
                names = [f"{base}.{a.name}" for a in node.names]
            elif isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            else:
                continue
            out += [(mod, n, node.lineno) for n in names if n.split(".")[0] in ("crawld", "bridges")]
    return out


def seam_violations(found) -> list[str]:
    """The imports of `found` ((module, name, line) ...) that cross a seam."""
    wrong = []
    for m, n, line in found:
        if area(n) not in ALLOWED[area(m)] | {area(m)}:
            wrong.append(f"{m}:{line} imports {n} ({area(m)} may use {sorted(ALLOWED[area(m)])})")
        # outside crawld/robots/nao/ the NAO is reached through crawld.robots (get, or the NAO
        # default for what exists only for it: its bridges and benches); the core, the daemon,
        # the link and telemetry take the robot they are given, so they name none
        for folder in ROBOT_FOLDERS:  # each robot's folder: only itself imports it
            own = f"crawld.robots.{folder}"
            if (n == own or n.startswith(own + ".")) and not (m == own or m.startswith(own + ".")):
                wrong.append(f"{m}:{line} imports {n}: only through crawld.robots")
        if n == "crawld.robots.NAO" and area(m) in ("core", "daemon", "link", "telemetry"):
            wrong.append(f"{m}:{line} names the NAO: take the robot as an argument")
    return wrong


def test_no_import_crosses_a_seam_and_only_the_nao_folder_imports_the_nao():
    wrong = seam_violations(imports())
    assert not wrong, "\n".join(wrong)


def test_a_crossing_import_is_caught():
    assert seam_violations([("crawld.core.cpg", "crawld.robots.nao.joints.LIMBS", 1)])
    assert seam_violations([("crawld.core.cpg", "crawld.daemon.loop.Ticker", 1)])
    assert seam_violations([("crawld.daemon.controller", "crawld.robots.NAO", 1)])
    assert seam_violations([("bridges.sim.mujoco_world", "crawld.robots.icub.prepare", 1)])
    assert seam_violations([("crawld.robots.nao.joints", "crawld.robots.icub.joints", 1)])
    assert seam_violations([("crawld.config.sections", "crawld.robots.available", 1)])


def test_the_walk_covers_every_robot_folder():
    assert {"nao", "icub"} <= set(ROBOT_FOLDERS)
    walked = {m for m, _, _ in imports()}
    assert {"crawld.robots.icub", "crawld.robots.icub.prepare"} <= walked
    assert seam_violations([("bridges.sim.world", "crawld.robots.nao.kinematics", 1)])
    assert seam_violations([("crawld.link.protocol", "crawld.tools.cli", 1)])
    assert not seam_violations([("bridges.sim.world", "crawld.robots.NAO", 1),
                                ("crawld.robots.nao.kinematics", "crawld.core.rotations", 1)])


def test_the_walk_sees_function_local_and_relative_imports():
    found = {(m, n) for m, n, _ in imports()}
    assert ("crawld.daemon.run", "crawld.telemetry.stream") in found  # imported in main()
    assert ("crawld", "crawld.tools.cli.main") not in found  # __main__ is crawld.__main__
    assert ("crawld.__main__", "crawld.tools.cli.main") in found
    assert any(area(m) == "core" for m, _, _ in imports())


def test_no_module_is_much_over_400_lines():
    long = {str(p.relative_to(ROOT)): n for p in [*ROOT.joinpath("crawld").rglob("*.py"),
                                                    *ROOT.joinpath("bridges").rglob("*.py")]
            if (n := len(p.read_text().splitlines())) > 430}
    assert not long, f"split along a real seam: {long}"
