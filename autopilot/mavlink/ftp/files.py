"""The files the vehicle serves over MAVLink FTP: a read-only tree held in memory.

The vehicle has no file system of its own to expose; what it serves are
files generated at start-up (the component metadata of
`autopilot.mavlink.component_metadata`).  Directories are implied by the
files' paths.  Paths are compared without leading, trailing or repeated
slashes, so ``/etc/extras/x``, ``etc/extras/x`` (MAVSDK strips the
``mftp://`` and sends the rest) and ``etc//extras/x/`` name the same file;
``..`` never escapes the root (it names nothing).
"""

from __future__ import annotations

from collections.abc import Mapping
from types import MappingProxyType

__all__ = ["FileTree", "normalise_path"]


def normalise_path(path: str) -> tuple[str, ...] | None:
    """The path's components (() for the root), or None for a path that can name nothing (``..``)."""
    parts = tuple(p for p in path.split("/") if p not in ("", "."))
    return None if ".." in parts else parts


class FileTree:
    """Read-only files by path, and the directory listings they imply.

    Parameters
    ----------
    files : mapping of str to bytes
        Path (``/`` separated) to content.
    """

    def __init__(self, files: Mapping[str, bytes] | None = None):
        by_parts: dict[tuple[str, ...], bytes] = {}
        for path, content in (files or {}).items():
            parts = normalise_path(path)
            if not parts:
                raise ValueError(f"file path {path!r} names no file")
            by_parts[parts] = bytes(content)
        self._files = MappingProxyType(by_parts)
        dirs: dict[tuple[str, ...], dict[str, int | None]] = {(): {}}
        for parts, content in sorted(by_parts.items()):
            for depth in range(len(parts)):
                parent, name = parts[:depth], parts[depth]
                is_file = depth == len(parts) - 1
                dirs.setdefault(parent, {})[name] = len(content) if is_file else None
                if not is_file:
                    dirs.setdefault(parts[: depth + 1], {})
        overlap = [p for p in by_parts if p in dirs]
        if overlap:
            raise ValueError(f"{'/'.join(overlap[0])} is both a file and a directory")
        self._dirs = {d: tuple(sorted(entries.items())) for d, entries in dirs.items()}

    def read(self, path: str) -> bytes | None:
        """The content of the file at ``path``, or None if there is none."""
        parts = normalise_path(path)
        return None if parts is None else self._files.get(parts)

    def listing(self, path: str) -> tuple[tuple[str, int | None], ...] | None:
        """The entries of the directory at ``path`` as (name, size or None for a directory), sorted; None if none."""
        parts = normalise_path(path)
        return None if parts is None else self._dirs.get(parts)

    @property
    def paths(self) -> tuple[str, ...]:
        """Every file's path, ``/``-joined, sorted."""
        return tuple(sorted("/".join(p) for p in self._files))
