"""The project's own promises: the README's commands are what CI runs."""

from __future__ import annotations

from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_ci_runs_the_readme_test_command():
    readme = (ROOT / "README.md").read_text()
    ci = (ROOT / ".ci" / "run").read_text()
    command = 'pip install -e ".[test]" && python -m pytest'
    assert command in readme
    assert command in ci.splitlines()[-1]


def test_sim_imports_nothing_else_of_the_project():
    for path in (ROOT / "sim").rglob("*.py"):
        text = path.read_text()
        for other in ("autopilot", "groundstation"):
            assert f"import {other}" not in text and f"from {other}" not in text, path


def test_autopilot_never_imports_the_ground_station():
    for path in (ROOT / "autopilot").rglob("*.py"):
        text = path.read_text()
        assert "import groundstation" not in text and "from groundstation" not in text, path


def _imports(path):
    import ast

    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            yield node.module
        elif isinstance(node, ast.Import):
            yield from (alias.name for alias in node.names)


#: The simulated world: what only the harness around the onboard software may reach.
_WORLD = ("sim.world", "sim.plant", "sim.sensors", "sim.environment")
#: Offline tools on headless flights, not onboard code: they run the world as the harness does.
_HARNESS_SIDE = ("sitl", "study")
#: An offline estimator benchmark inside estimation/ (records a World's readings); not flight code.
_WORLD_ALLOWED_FILES = ("autopilot/estimation/benchmark.py",)


def test_the_onboard_software_never_imports_the_world():
    """Onboard code gets readings and the battery's measurement; sim.params, euler_model, frames are its model."""
    for path in (ROOT / "autopilot").rglob("*.py"):
        rel = path.relative_to(ROOT)
        if rel.parts[1] in _HARNESS_SIDE or rel.as_posix() in _WORLD_ALLOWED_FILES:
            continue
        for name in _imports(path):
            assert not name.startswith(_WORLD), f"{rel}: imports {name}"
        for name in _from_imported_names(path):  # from sim import world
            assert not name.startswith(_WORLD), f"{rel}: imports {name}"


def _from_imported_names(path):
    import ast

    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            yield from (f"{node.module}.{alias.name}" for alias in node.names)


def test_wire_imports_nothing_else_of_the_project():
    for path in (ROOT / "autopilot" / "wire").rglob("*.py"):
        for name in _imports(path):
            if name.split(".")[0] in ("autopilot", "sim", "groundstation"):
                assert name == "autopilot.wire" or name.startswith("autopilot.wire."), f"{path}: imports {name}"


def test_ground_station_shares_only_the_wire():
    """The ground station reaches the vehicle over MAVLink only: it may import autopilot.wire and sim.frames."""
    for path in (ROOT / "groundstation").rglob("*.py"):
        for name in _imports(path):
            if name.split(".")[0] in ("autopilot", "sim"):
                assert name == "sim.frames" or name.startswith("autopilot.wire"), f"{path}: imports {name}"