"""Shared fixtures and test settings."""

from __future__ import annotations

import fcntl
import os
import sys
import tempfile
from pathlib import Path

# An environment with PYTHONDONTWRITEBYTECODE (this machine's sets it) makes every process the suite starts compile
# the project's source again, and pytest rewrite every test module's asserts again (seconds each, a hundred
# processes): the suite keeps the bytecode out of the source tree instead, under .pytest_cache/pycache, for this
# process, its xdist workers and every process a test starts.
if sys.dont_write_bytecode:
    _prefix = str(Path(__file__).resolve().parent.parent / ".pytest_cache" / "pycache")
    sys.dont_write_bytecode, sys.pycache_prefix = False, _prefix
    os.environ.pop("PYTHONDONTWRITEBYTECODE", None)
    os.environ["PYTHONPYCACHEPREFIX"] = _prefix
os.environ.setdefault("MAVLINK20", "1")  # before any pymavlink import
os.environ.setdefault("TEXTUAL_ANIMATIONS", "none")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # small matrices: threads only cost
# quad-autopilot keeps its parameters under $XDG_STATE_HOME by default: never the user's real home in tests
# (every process a test starts inherits this; AutopilotSubprocess also gives each process its own --state-dir)
os.environ["XDG_STATE_HOME"] = tempfile.mkdtemp(prefix="quadpilot-test-state-")

import pytest  # noqa: E402
from hypothesis import settings  # noqa: E402

from sim.params import load_vehicle  # noqa: E402

# Shared, noisy machines: no per-example deadlines (they flake, they test nothing).
# The suite is deterministic (the same examples on every run and machine, so CI never fails on a new random
# draw); `HYPOTHESIS_PROFILE=explore python -m pytest` searches afresh with more examples, to find new bugs.
settings.register_profile("quadpilot", deadline=None, print_blob=True, derandomize=True)
settings.register_profile("explore", deadline=None, print_blob=True, max_examples=1000)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "quadpilot"))


@pytest.fixture(scope="session")
def vehicle():
    """The default vehicle (OS4-like)."""
    return load_vehicle("default")


#: The suite's longest files (each 9-41 s of test time on the 2-core machine), longest first, handed out first:
#: under ``--dist loadfile`` a long file handed out last keeps one worker busy while the other has nothing left to
#: do.  pyproject's ``--no-loadscope-reorder`` keeps this order (xdist's default hands out the files with the most
#: tests first, which put the long end-to-end files, a few slow tests each, last).
LONGEST_FIRST = ("tests/autopilot/test_mavsdk_navigation.py", "tests/groundstation/test_client_robustness.py",
                 "tests/autopilot/test_reliability_e2e.py", "tests/groundstation/test_client_e2e.py",
                 "tests/autopilot/test_study.py", "tests/autopilot/test_autopilot_e2e.py",
                 "tests/autopilot/test_mavproxy.py", "tests/autopilot/test_failsafes.py",
                 "tests/autopilot/test_navigation_protocol.py", "tests/autopilot/test_mavsdk.py",
                 "tests/autopilot/test_tcp_link.py", "tests/groundstation/test_tui_inprocess.py",
                 "tests/autopilot/test_study_dask.py", "tests/autopilot/test_log_download_e2e.py",
                 "tests/groundstation/test_client_inprocess.py", "tests/autopilot/test_takeoff_ramp.py",
                 "tests/autopilot/test_modes.py", "tests/groundstation/test_sitl.py",
                 "tests/autopilot/mavlink/test_ftp.py", "tests/autopilot/test_calibration.py")  # fmt: skip


def pytest_collection_modifyitems(config, items):
    """The longest files first (`LONGEST_FIRST`, a stable sort: each file's tests keep their order); every
    end-to-end test (marked ``e2e``) asks for the warm-up first; the fast tier never pays it."""
    rank = {path: i for i, path in enumerate(LONGEST_FIRST)}
    items.sort(key=lambda item: rank.get(item.nodeid.split("::", 1)[0], len(rank)))
    for item in items:
        if item.get_closest_marker("e2e") is not None and "warm_numba_cache" not in item.fixturenames:
            item.fixturenames.insert(0, "warm_numba_cache")  # session scope: set up before any module's processes


@pytest.hookimpl(tryfirst=True)
def pytest_sessionstart(session):
    """A whole-suite run on a cold numba cache (a fresh clone) compiles the flight code first, in two processes.

    `autopilot.sitl.warmup.compile_side_by_side`: the two halves of the warm-up
    at once, each saved to the on-disk cache, so neither xdist worker compiles
    a kernel the other is compiling too.  Runs in the controller (or the one
    process), before any worker starts; not for a run of chosen files (they
    compile what they fly), nor on a warm cache (a second session loads).
    """
    config = session.config
    if hasattr(config, "workerinput") or config.args_source != pytest.Config.ArgsSource.TESTPATHS:
        return
    from autopilot.sitl.warmup import cache_is_cold, compile_side_by_side

    if cache_is_cold():
        reporter = config.pluginmanager.get_plugin("terminalreporter")
        say = reporter.write_line if reporter is not None else print
        say("quadpilot tests: a cold numba cache: compiling the flight code in two processes (once per clone) ...")
        say(f"quadpilot tests: ... compiled in {compile_side_by_side():.0f} s")


@pytest.hookimpl(tryfirst=True)
def pytest_runtest_setup(item):
    """Tell `tests.processes` whether this test (and the module fixtures it sets up) may start processes."""
    from tests import processes

    processes.RUNNING_E2E = item.get_closest_marker("e2e") is not None


@pytest.fixture(scope="session")
def warm_numba_cache(tmp_path_factory):
    """Compile every numba kernel once, before any test starts an autopilot subprocess.

    On a fresh clone the on-disk cache is empty: a subprocess would otherwise
    spend its first tens of seconds compiling while a test waits for it.  The
    warm-up is ``quad-autopilot``'s own (`autopilot.sitl.warmup.warm_up`); with a
    warm cache it only loads the kernels.  Only ``e2e`` tests request it (see
    `pytest_collection_modifyitems`): an in-process test compiles what it flies.
    Under pytest-xdist the workers take turns (a file lock in the run's shared
    temporary folder): the first compiles, the others then only load.
    """
    from autopilot.sitl.warmup import warm_up

    say = lambda text: print(f"\nquadpilot tests: {text}", flush=True)  # noqa: E731
    if os.environ.get("PYTEST_XDIST_WORKER") is None:  # one process: nobody to take turns with
        warm_up(say=say)
        return
    # the workers' basetemps (popen-gwN) share this run's folder: the lock is this run's, not other sessions'
    with open(tmp_path_factory.getbasetemp().parent / "numba-warm-up.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)  # released when the file closes
        warm_up(say=say)


# ---------------------------------------------------------------- what numba compiled in this session
# Every kernel is cache=True: a second session on the same clone must compile none of the project's kernels.
# The terminal summary says how many it compiled (each xdist worker reports its own through workeroutput).
_compiled: list[str] = []  # this process's compilations of project kernels (module.qualname)


def pytest_configure(config):
    from numba.core import event

    class ProjectCompiles(event.Listener):
        def on_start(self, ev):
            func = ev.data["dispatcher"].py_func
            if func.__module__.startswith(("sim.", "autopilot.")):  # a test's own uncached njit is no cache miss
                _compiled.append(f"{func.__module__}.{func.__qualname__}")

        def on_end(self, ev):
            pass

    if not hasattr(config, "workerinput"):  # the controller (or a run without xdist) sums the workers' lists
        config._quadpilot_compiled = []
    event.register("numba:compile", ProjectCompiles())  # for the whole session


def pytest_sessionfinish(session):
    config = session.config
    if hasattr(config, "workeroutput"):
        config.workeroutput["quadpilot_compiled"] = list(_compiled)
    else:
        config._quadpilot_compiled.extend(_compiled)


@pytest.hookimpl(optionalhook=True)  # pytest-xdist's hook: a worker finished
def pytest_testnodedown(node, error):
    node.config._quadpilot_compiled.extend(getattr(node, "workeroutput", {}).get("quadpilot_compiled", []))


def pytest_terminal_summary(terminalreporter, config):
    compiled = getattr(config, "_quadpilot_compiled", None)
    if compiled is None:
        return
    kinds = len(set(compiled))
    terminalreporter.write_line(
        f"numba: {len(compiled)} compilations of {kinds} project kernels in this session"
        + (" (a cold cache: the next session on this clone only loads them)" if compiled
           else " (all loaded from the cache)")
    )
