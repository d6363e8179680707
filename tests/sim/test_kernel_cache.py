"""sim.kernel_cache: a cached kernel is compiled again when a module it calls into changes."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

CALLEE = """
from sim.kernel_cache import njit

OFFSET = {offset}


@njit()
def f(x):
    return x + OFFSET
"""
CALLER = """
from sim.kernel_cache import njit
from . import callee


@njit()
def g(x):
    return callee.f(x) * 10
"""


def _run(root: Path, cache: Path) -> str:
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(root), str(Path(__file__).resolve().parents[2])]),
               NUMBA_CACHE_DIR=str(cache))  # fmt: skip
    code = "from pkg.caller import g; print(g(1))"
    return subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True).stdout


@pytest.mark.parametrize("edit", ["constant", "comment"])
def test_a_kernel_that_calls_into_a_changed_module_is_compiled_again(tmp_path, edit):
    pkg = tmp_path / "src" / "pkg"
    pkg.mkdir(parents=True)
    (pkg / "__init__.py").write_text("")
    (pkg / "callee.py").write_text(CALLEE.format(offset=1))
    (pkg / "caller.py").write_text(textwrap.dedent(CALLER))
    cache = tmp_path / "cache"
    assert _run(tmp_path / "src", cache).split()[0] == "20"
    assert _run(tmp_path / "src", cache).split()[0] == "20"  # (loaded from the cache)
    if edit == "constant":
        (pkg / "callee.py").write_text(CALLEE.format(offset=2))  # the caller's file is untouched
        assert _run(tmp_path / "src", cache).split()[0] == "30"
    else:
        (pkg / "callee.py").write_text(CALLEE.format(offset=1) + "# a comment\n")
        assert _run(tmp_path / "src", cache).split()[0] == "20"
    (clone,) = cache.glob("quadpilot-*")  # one folder per clone under a shared NUMBA_CACHE_DIR
    dirs = sorted(p.name for p in clone.iterdir())
    assert [d.rsplit("-", 1)[0] for d in dirs] == ["pkg.callee", "pkg.caller"]  # the stale directories removed
