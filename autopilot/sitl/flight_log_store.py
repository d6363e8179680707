"""The flight logs of ``--log-dir`` as the log protocol's `LogStore`: PX4 SITL serves its .ulg files, we serve these.

The flight log is our onboard log, the one of a run (``quadpilot-STAMP.parquet``
or ``.csv``; the .tlog beside it is the radio traffic, which a ground station
records for itself).  One entry per run, oldest first, dated by the file's
modification time as PX4 dates its logs.  The log being written is listed
with its size at that moment and read without touching the writer's files:
a CSV log is one appended file, read up to the listed size; a Parquet log
is a directory of finished part files until the run ends, so what is served
is their merge into a private snapshot (rebuilt when new parts have landed),
a complete Parquet file of the rows so far.  LOG_ERASE deletes every listed
log but the one being written.
"""

from __future__ import annotations

import os
import shutil
import tempfile
from pathlib import Path

from autopilot.mavlink.log_store import LogEntry
from autopilot.sitl.flight_log import merge_parts_into

__all__ = ["FlightLogStore"]

_PARTS = ".parts"


class FlightLogStore:
    """The flight logs in ``log_dir``.

    Parameters
    ----------
    log_dir : Path
        ``--log-dir``.
    live : FlightLog or None
        The log this run is writing (never erased; a Parquet one is served as a snapshot).
    """

    def __init__(self, log_dir: os.PathLike | str, live=None):
        self.log_dir = Path(log_dir)
        self.live = live
        self._snapshots = Path(tempfile.mkdtemp(prefix="quadpilot-log-snapshots-"))
        self._snapshot_parts: dict[Path, int] = {}
        self._listed: list[Path] = []  # the logs (files or part directories) of the last list
        self._open: tuple[Path, object] | None = None

    def entries(self) -> list[LogEntry]:
        out, listed = [], []
        for path in sorted(self.log_dir.glob("quadpilot-*")):
            try:
                if path.is_file() and path.suffix in (".parquet", ".csv"):
                    st = path.stat()
                    out.append(LogEntry(path, int(st.st_mtime), st.st_size))
                elif path.is_dir() and path.name.endswith(".parquet" + _PARTS):
                    merged = path.with_name(path.name[: -len(_PARTS)])
                    if merged.exists():
                        continue  # a run just closed: its merged file is listed
                    snapshot = self._snapshot(path)
                    size = snapshot.stat().st_size if snapshot is not None else 0
                    out.append(LogEntry(snapshot or path, int(path.stat().st_mtime), size))
                else:
                    continue
            except OSError:
                continue  # gone while listing
            listed.append(path)
        self._listed = listed
        return out

    def read(self, entry: LogEntry, offset: int, count: int) -> bytes:
        path = Path(entry.key)
        try:
            if self._open is None or self._open[0] != path:
                self._close_file()
                self._open = (path, open(path, "rb"))  # noqa: SIM115 - kept open across chunks
            f = self._open[1]
            f.seek(offset)
            return f.read(count)
        except OSError:
            self._close_file()
            return b""

    def erase(self) -> None:
        self._close_file()
        keep = set()
        if self.live is not None and not self.live.closed:
            keep = {self.live.path, self.live.parts_dir}
        for path in self._listed or [p for p in self.log_dir.glob("quadpilot-*")]:
            if path in keep or not (path.suffix in (".parquet", ".csv") or path.name.endswith(_PARTS)):
                continue
            try:
                shutil.rmtree(path) if path.is_dir() else path.unlink()
            except OSError:
                pass
        self._listed = []

    def close(self) -> None:
        """Remove the snapshots."""
        self._close_file()
        shutil.rmtree(self._snapshots, ignore_errors=True)

    def _snapshot(self, parts_dir: Path) -> Path | None:
        """The rows of ``parts_dir`` so far as one Parquet file (None before the first part)."""
        snapshot = self._snapshots / parts_dir.name[: -len(_PARTS)]
        n = len(list(parts_dir.glob("part-*.parquet")))
        if self._snapshot_parts.get(parts_dir) != n or not snapshot.exists():
            if self._open is not None and self._open[0] == snapshot:
                self._close_file()
            if not merge_parts_into(parts_dir, snapshot):
                return None
            self._snapshot_parts[parts_dir] = n
        return snapshot

    def _close_file(self) -> None:
        if self._open is not None:
            self._open[1].close()
            self._open = None
