"""The warm-up (`autopilot.sitl.warmup`): after it, a flight compiles nothing and loads no kernel.

The check runs in a fresh interpreter, so that nothing another test flew
earlier in this session counts as warmed up.
"""

from __future__ import annotations

import pytest

import json
import subprocess
import sys
from pathlib import Path

import numba

from autopilot.sitl.warmup import (COMPILING_TEXT, PARTS, CompileWatch, cache_is_cold, compile_side_by_side,
                                   dispatcher_signatures, warm_up_part)


ROOT = Path(__file__).resolve().parents[2]

_FLIGHT_AFTER_WARM_UP = r"""
import json, math
from pymavlink.dialects.v20 import common as M
from autopilot.sitl.warmup import CompileWatch, dispatcher_signatures, warm_up
from autopilot.autopilot import AutopilotOptions
from sim.params import load_vehicle
from tests.autopilot.flight import VEHICLE, Flight

warm_up()
before = dispatcher_signatures()
with CompileWatch() as watch:
    for position_sensor in (True, False):
        f = Flight(load_vehicle("default"), AutopilotOptions(position_sensor=position_sensor))
        f.take_off()
        f.set_param("QP_CTRL", 1)  # LQG -> SDRE in flight
        f.run(1.0)
        if position_sensor:
            f.send(M.MAVLink_set_position_target_local_ned_message(0, *VEHICLE, M.MAV_FRAME_LOCAL_NED, 0b110111111000,
                                                                    1.0, 0.5, -2.0, 0, 0, 0, 0, 0, 0, 0, 0))
            f.run(1.0)
        f.set_param("QP_CTRL", 0)  # and back
        f.run(0.5)
        acks, _ = f.command(M.MAV_CMD_NAV_LAND, *[math.nan] * 7)
        f.run(3.0)
after = dispatcher_signatures()
grown = {k: (before.get(k, 0), n) for k, n in after.items() if n != before.get(k, 0)}
twice = {k: n for k, n in before.items() if n > 1}
print(json.dumps({"compiled": watch.compiled, "grown": grown, "dispatchers": len(after), "twice": twice}))
"""


@pytest.mark.e2e  # a fresh interpreter (see pyproject's markers)
def test_a_flight_after_the_warm_up_compiles_and_loads_no_kernel():
    proc = subprocess.run([sys.executable, "-c", _FLIGHT_AFTER_WARM_UP], cwd=ROOT, capture_output=True, text=True,
                          timeout=1200)  # fmt: skip
    assert proc.returncode == 0, proc.stderr[-3000:]
    report = json.loads(proc.stdout.strip().splitlines()[-1])
    assert report["dispatchers"] > 30  # the plant's, the sensors', the estimator's, the controllers' kernels
    assert report["compiled"] == [], report
    assert report["grown"] == {}, report  # not even a load from the disk cache once the link is up
    # one specialisation of each kernel (a literal argument or a writable array would compile a second, cold)
    assert report["twice"] == {}, report


@pytest.mark.e2e  # a fresh interpreter (see pyproject's markers)
def test_the_flight_code_does_not_import_python_control_matplotlib_or_scipy_stats():
    """Every quad-autopilot and quad-study process imports the flight code and warms it up (the steady filter's
    design included): these cost seconds to import."""
    script = ("import sys, autopilot.sitl.loop, autopilot.sitl.headless, autopilot.study.cli; "
              "from autopilot.sitl.warmup import warm_up; warm_up(); "
              "print(sorted(m for m in ('control', 'matplotlib', 'scipy.stats') if m in sys.modules))")  # fmt: skip
    proc = subprocess.run([sys.executable, "-c", script], cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert proc.stdout.strip() == "[]"


def test_compile_watch_sees_a_compilation_and_says_so_once():
    said = []

    @numba.njit  # not cached: compiled here, whatever the disk holds
    def twice(x):
        return 2 * x

    with CompileWatch(on_first=lambda: said.append(COMPILING_TEXT)) as watch:
        twice(1.0)
        twice(2)  # a second signature: a second compilation, not a second message
    assert said == [COMPILING_TEXT]
    assert watch.compiled == ["test_compile_watch_sees_a_compilation_and_says_so_once.<locals>.twice"] * 2
    twice(3.0)  # after the block: not counted
    assert len(watch.compiled) == 2


def test_dispatcher_signatures_names_the_project_kernels():
    import sim.plant  # noqa: F401 - loaded, so its kernels are listed

    names = dispatcher_signatures()
    assert any(k.startswith("sim.plant.") for k in names)
    assert all(k.startswith(("sim.", "autopilot.")) for k in names)


@pytest.mark.e2e  # two fresh interpreters
def test_the_two_halves_side_by_side_leave_a_warm_cache():
    """What a cold suite runs first (tests/conftest.py): both parts succeed, and the main kernels are then cached."""
    assert set(PARTS) == {"estimators_and_world", "controllers"}
    assert compile_side_by_side() > 0.0
    assert cache_is_cold() is False


_PARTS_THEN_WARM_UP = r"""
import json, sys
from numba.core.registry import CPUDispatcher
from autopilot.sitl.warmup import CompileWatch, warm_up, warm_up_part

def signatures():  # by kernel (a module importing a kernel of another lists it again under its own name)
    return {f"{d.py_func.__module__}.{d.py_func.__qualname__}": len(d.signatures) for m in list(sys.modules.values())
            if m is not None for d in list(vars(m).values()) if isinstance(d, CPUDispatcher)}

warm_up_part("controllers")
controllers = signatures()
warm_up_part("estimators_and_world")
both = signatures()
with CompileWatch() as watch:
    warm_up()
after = signatures()
grown = {k: (both.get(k, 0), n) for k, n in after.items() if n != both.get(k, 0)}
print(json.dumps({"controllers": controllers, "both": both, "compiled": watch.compiled, "grown": grown}))
"""


@pytest.mark.e2e  # a fresh interpreter
def test_the_two_halves_keep_apart_and_together_reach_all_the_warm_up_does():
    """A part compiles its own half only (the one done first never compiles what the other is still compiling),
    and the two reach every kernel and signature `warm_up` does: after them it compiles and loads nothing."""
    proc = subprocess.run([sys.executable, "-c", _PARTS_THEN_WARM_UP], cwd=ROOT, capture_output=True, text=True,
                          timeout=1200)  # fmt: skip
    assert proc.returncode == 0, proc.stderr[-3000:]
    report = json.loads(proc.stdout.strip().splitlines()[-1])
    controllers = report["controllers"]
    assert controllers.get("autopilot.control.sample.sdre_sample_kernel", 0) == 1
    assert controllers.get("autopilot.onboard_sample.onboard_sample_kernel", 0) == 1
    assert controllers.get("sim.plant.plant_run", 0) == 0, controllers  # the world is the other half's
    assert controllers.get("sim.sensors._imu_kernel_state", 0) == 0, controllers
    assert report["both"].get("sim.plant.plant_run", 0) == 1
    assert report["compiled"] == [] and report["grown"] == {}, report


def test_a_warm_up_part_is_named_or_refused_by_name():
    with pytest.raises(ValueError, match="part: must be one of"):
        warm_up_part("everything")


def test_a_cold_start_compiles_side_by_side_and_says_so_and_a_warm_one_does_not(monkeypatch):
    from autopilot.sitl import warmup

    said, ran = [], []
    watch = CompileWatch(on_first=lambda: said.append(COMPILING_TEXT))
    monkeypatch.setattr(warmup, "compile_side_by_side", lambda: ran.append(1) or 1.0)
    monkeypatch.setattr(warmup, "cache_is_cold", lambda: False)
    warmup.compile_cold_cache_side_by_side(watch)
    assert ran == [] and said == [] and watch.compiled == []
    monkeypatch.setattr(warmup, "cache_is_cold", lambda: True)
    warmup.compile_cold_cache_side_by_side(watch)
    assert ran == [1] and said == [COMPILING_TEXT] and watch.compiled == ["compile_side_by_side"]
    monkeypatch.setattr(warmup, "compile_side_by_side", lambda: (_ for _ in ()).throw(RuntimeError("a part failed")))
    warmup.compile_cold_cache_side_by_side(watch)  # a failed part leaves the compiling to warm_up: no error here
