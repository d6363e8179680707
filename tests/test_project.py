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

#: The onboard parts: the modules of autopilot/ (the Autopilot and its parts) and of autopilot/flight/.
_PARTS = ("autopilot/*.py", "autopilot/flight/*.py")
#: Reaching into another object's private attribute ("path: expression"), with why it is kept. None.
_PRIVATE_ACCESS_ALLOWED: dict[str, str] = {}


def _private_accesses(path):
    """(line, expression) of every ``x._name`` in ``path`` where x is not ``self`` or ``cls`` (dunders aside)."""
    import ast

    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Attribute) and node.attr.startswith("_") and not node.attr.startswith("__"):
            if not (isinstance(node.value, ast.Name) and node.value.id in ("self", "cls")):
                yield node.lineno, ast.unparse(node)


def test_no_onboard_part_reaches_into_another_objects_private_attributes():
    """Each part is handed what it needs (values, views, callbacks named for what they do), never another's ``_x``."""
    found = []
    for pattern in _PARTS:
        for path in sorted(ROOT.glob(pattern)):
            rel = path.relative_to(ROOT).as_posix()
            found += [f"{rel}:{line}: {text}" for line, text in _private_accesses(path)
                      if f"{rel}: {text}" not in _PRIVATE_ACCESS_ALLOWED]  # fmt: skip
    assert not found, "private attributes of another object:\n" + "\n".join(found)


#: Modules of autopilot/flight/ that are not the mode machine's parts, and may name it (why).
_MODE_MACHINE_SIBLINGS = {
    "autopilot/flight/modes.py": "the mode machine itself",
}

#: The parts beside the mode machine, the protocol each is handed it as (autopilot.flight.mode_interfaces).
_MODE_MACHINE_VIEWS = {
    "autopilot/flight/failsafes.py": "FailsafeHost",
    "autopilot/mavlink/vehicle_commands.py": "CommandHost",
    "autopilot/mavlink/mission_bridge.py": "MissionHost",
    "autopilot/mavlink/setpoints.py": "SetpointHost",
    "autopilot/mavlink/manual_input.py": "StickHost",
}


def _protocol_members(protocol) -> set[str]:
    import typing

    names = set()
    for cls in protocol.__mro__:
        if cls in (object, typing.Protocol, typing.Generic) or not getattr(cls, "_is_protocol", False):
            continue
        names |= {n for n in vars(cls) if not n.startswith("_")} | set(getattr(cls, "__annotations__", {}))
    return names


def _names_used_on_modes(path) -> set[str]:
    """Attributes read or called on ``self.modes`` and on the local names bound to it (``m = self.modes``)."""
    import ast

    def is_modes(node):
        return isinstance(node, ast.Attribute) and node.attr == "modes" and isinstance(node.value, ast.Name) \
            and node.value.id == "self"

    tree = ast.parse(path.read_text())
    aliases = {"modes"}  # a constructor argument
    for node in ast.walk(tree):
        if isinstance(node, ast.Assign):
            pairs = []
            for target in node.targets:
                if isinstance(target, ast.Tuple) and isinstance(node.value, ast.Tuple):
                    pairs += list(zip(target.elts, node.value.elts, strict=False))
                else:
                    pairs.append((target, node.value))
            aliases |= {t.id for t, v in pairs if isinstance(t, ast.Name) and is_modes(v)}
    used = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Attribute) and (is_modes(node.value) or (
                isinstance(node.value, ast.Name) and node.value.id in aliases)):  # fmt: skip
            used.add(node.attr)
    return used


def test_the_parts_beside_the_mode_machine_see_it_only_through_their_protocol():
    """Failsafes and MAVLink handlers: no ModeMachine import, nothing used outside their protocol, all provided."""
    from autopilot.flight import mode_interfaces
    from autopilot.flight.modes import ModeConfig, ModeMachine

    machine = ModeMachine(ModeConfig(), position_sensor=True, ground_z_m=0.0, hover_thrust_n=5.0)
    for rel, name in _MODE_MACHINE_VIEWS.items():
        path = ROOT / rel
        assert "autopilot.flight.modes.ModeMachine" not in set(_from_imported_names(path)), rel
        members = _protocol_members(getattr(mode_interfaces, name))
        outside = _names_used_on_modes(path) - members
        assert not outside, f"{rel} uses {sorted(outside)} of the mode machine, outside {name}"
        missing = {m for m in members if not hasattr(machine, m)}
        assert not missing, f"ModeMachine lacks {sorted(missing)} of {name}"


def test_the_parts_are_not_handed_their_owner():
    """The Autopilot's parts never import the Autopilot, the mode machine's parts never the ModeMachine."""
    for path in sorted(ROOT.glob("autopilot/*.py")):
        rel = path.relative_to(ROOT).as_posix()
        if rel != "autopilot/autopilot.py":
            assert "autopilot.autopilot.Autopilot" not in set(_from_imported_names(path)), rel
    for path in sorted(ROOT.glob("autopilot/flight/*.py")):
        rel = path.relative_to(ROOT).as_posix()
        if rel not in _MODE_MACHINE_SIBLINGS:
            assert "autopilot.flight.modes.ModeMachine" not in set(_from_imported_names(path)), rel


def test_every_kernel_is_cached_through_sim_kernel_cache():
    """numba's own cache keys a kernel on its file alone (stale after a change to a module it calls into):
    the project's kernels are decorated by `sim.kernel_cache.njit`, whose cache follows every module they import."""
    offenders = [str(p.relative_to(ROOT)) for pkg in ("sim", "autopilot") for p in (ROOT / pkg).rglob("*.py")
                 if "numba.njit(" in p.read_text() or "@numba.jit" in p.read_text()]  # fmt: skip
    assert offenders == ["sim/kernel_cache.py"]


def test_no_class_grows_far_beyond_300_lines():
    """Issue 14's rule for a class in the project's packages: about 300 lines (320 at most: a few lines of slack)."""
    import ast

    long = []
    for package in ("autopilot", "groundstation", "sim"):
        for path in (ROOT / package).rglob("*.py"):
            for node in ast.walk(ast.parse(path.read_text())):
                if isinstance(node, ast.ClassDef) and node.end_lineno - node.lineno + 1 > 320:
                    long.append(f"{path.relative_to(ROOT)}:{node.lineno} {node.name}")
    assert not long, long
