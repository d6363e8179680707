"""The project's numba decorator, whose on-disk cache cannot go stale when another file changes.

numba keys a cached kernel on its own source file only: a kernel that calls
a kernel of another module, or folds in a constant imported from one, keeps
its compiled copy after that module changed (a ``git pull``, an edit) and
runs the old code.  :func:`njit` caches each module's kernels in a directory
named after a digest of the module's source and of every project module it
imports, directly or not (``<repository>/.numba-cache/``, or a folder per
clone under ``NUMBA_CACHE_DIR`` when that is set): a change to any of them starts an
empty directory, compiled once, and the module's older directories are
removed.  Imports are read from the source text (``import x``, ``from x
import y``, relative ones too), not executed.
"""

from __future__ import annotations

import hashlib
import os
import re
import shutil
import sys
from collections.abc import Callable
from pathlib import Path

import numba
from numba.core import config

__all__ = ["cache_dir_of", "njit"]

_IMPORT = re.compile(r"^[ \t]*(?:from[ \t]+([\w.]+)[ \t]+import[ \t]+([^#\n]*)|import[ \t]+([^#\n]*))", re.M)
_digests: dict[str, str] = {}  # module name: digest of its import closure (per process)
_pruned: set[Path] = set()


def njit(**options) -> Callable:
    """``numba.njit(cache=True, nogil=True, **options)`` as a decorator, cached where :func:`cache_dir_of` says."""

    def decorate(fn):
        previous = config.CACHE_DIR
        config.CACHE_DIR = str(cache_dir_of(fn.__module__))
        try:
            return numba.njit(cache=True, nogil=True, **options)(fn)
        finally:
            config.CACHE_DIR = previous

    return decorate


def cache_dir_of(module: str) -> Path:
    """Where the kernels of ``module`` (a loaded project module) are cached: one directory per source digest."""
    path = Path(sys.modules[module].__file__).resolve()
    root = path.parents[len(module.split(".")) - (0 if path.name == "__init__.py" else 1)]
    digest = _digest(module, root)
    user = os.environ.get("NUMBA_CACHE_DIR")
    # (under a shared NUMBA_CACHE_DIR each clone has its own folder, as numba keys its own by source folder)
    base = Path(user) / f"quadpilot-{hashlib.sha1(str(root).encode()).hexdigest()[:12]}" if user else root / ".numba-cache"
    here = base / f"{module}-{digest}"
    if here not in _pruned:  # the module's directories of other digests: stale
        _pruned.add(here)
        for old in base.glob(f"{module}-*"):
            if old != here and old.name[len(module) + 1 :].isalnum():
                shutil.rmtree(old, ignore_errors=True)
    return here


def _digest(module: str, root: Path) -> str:
    if module not in _digests:
        h = hashlib.sha256()
        for name in sorted(_closure(module, root)):
            h.update(name.encode() + b"\0" + _parsed(name, root)[1] + b"\0")
        _digests[module] = h.hexdigest()[:16]
    return _digests[module]


def _closure(module: str, root: Path) -> set[str]:
    """The project modules ``module`` imports, directly or not, and itself."""
    found: set[str] = set()
    todo = [module]
    while todo:
        name = todo.pop()
        if name not in found and _parsed(name, root) is not None:
            found.add(name)
            todo += _parsed(name, root)[2]
    return found


_files: dict[str, tuple[Path, bytes, list[str]] | None] = {}  # module: (source, its digest, what it imports)


def _parsed(name: str, root: Path) -> tuple[Path, bytes, list[str]] | None:
    """The source file of project module ``name``, its digest and the modules it imports (None: not the project's)."""
    if name not in _files:
        file = _source(name, root)
        if file is None:
            _files[name] = None
        else:
            text = file.read_bytes()
            package = name if file.name == "__init__.py" else name.rpartition(".")[0]
            imports = []
            for base, names, plain in _IMPORT.findall(text.decode("utf-8")):
                if plain:
                    imports += [n.split(" as ")[0].strip() for n in plain.split(",")]
                    continue
                target = _absolute(base, package)
                imports.append(target)
                imports += [f"{target}.{n.split(' as ')[0].strip()}" for n in names.strip("()\\ ").split(",")
                            if n.strip()]  # fmt: skip
            _files[name] = (file, hashlib.sha256(text).digest(), imports)
    return _files[name]


def _absolute(name: str, package: str) -> str:
    """``name`` of a ``from name import`` in ``package``, relative dots resolved."""
    dots = len(name) - len(name.lstrip("."))
    if not dots:
        return name
    parts = package.split(".")
    parts = parts[: len(parts) - dots + 1]
    rest = name[dots:]
    return ".".join(parts + ([rest] if rest else []))


def _source(name: str, root: Path) -> Path | None:
    """The source file of project module ``name`` under ``root`` (None: not the project's)."""
    if not name or not name.replace(".", "").replace("_", "").isalnum():
        return None
    base = root.joinpath(*name.split("."))
    for file in (base.with_suffix(".py"), base / "__init__.py"):
        if file.is_file():
            return file
    return None
