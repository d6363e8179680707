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


#: What the ground station may share with the autopilot (ARCHITECTURE.md: it reaches the vehicle only over
#: MAVLink, sharing at most the transport): the UDP transport, the generated dialect and codec, the signing
#: key format, the mission item as MISSION_ITEM_INT carries it (both ends of the mission protocol), the one
#: frame-conversion module, and the command-line argument types every tool shares.
GROUNDSTATION_MAY_IMPORT = {
    "autopilot.argtypes",
    "autopilot.link",
    "autopilot.mavlink._dialect",
    "autopilot.mavlink.codec",
    "autopilot.mavlink.mission_item",
    "autopilot.mavlink.param_meta",
    "autopilot.mavlink.param_encoding",
    "autopilot.mavlink.signing",
    "sim.frames",
}


def test_ground_station_shares_only_the_transport():
    import ast

    for path in (ROOT / "groundstation").rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                names = [node.module]
            elif isinstance(node, ast.Import):
                names = [alias.name for alias in node.names]
            else:
                continue
            for name in names:
                if name.split(".")[0] in ("autopilot", "sim"):
                    assert name in GROUNDSTATION_MAY_IMPORT, f"{path}: imports {name}"
