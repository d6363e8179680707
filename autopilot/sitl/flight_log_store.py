"""The flight logs of ``--log-dir`` as the log protocol's `LogStore`: PX4 SITL serves its .ulg files, we serve these.

The flight log is our onboard log, the one of a run (``quadpilot-STAMP.parquet``,
``.csv`` or ``.ulg``; the .tlog beside it is the radio traffic, which a ground station
records for itself).  One entry per run, oldest first, dated by the file's
modification time as PX4 dates its logs.  The log being written is listed
with its size at that moment and read without touching the writer's files:
a CSV or ULog log is one appended file, read up to the listed size; a Parquet log
is a directory of finished part files until the run ends, so what is served
is their merge into a private snapshot (rebuilt when new parts have landed),
a complete Parquet file of the rows so far.  That merge takes seconds for a
long flight (7 s for 200 s of flight on a loaded 2-core machine), so it runs
on a thread of its own: the first list of a live log answers None ("not
ready") until it is done, later ones the last snapshot at once while a newer
one is built; the control loop never waits for it.  A live Parquet log
before its first part (no rows yet) is not listed.  LOG_ERASE
deletes every listed log but the one being written.
"""

from __future__ import annotations

import itertools
import os
import shutil
import tempfile
from concurrent.futures import Future, ThreadPoolExecutor
from pathlib import Path

from autopilot.mavlink.log_store import LogEntry
from autopilot.sitl.flight_log import SUFFIXES, merge_parts_into

__all__ = ["FlightLogStore"]

_PARTS = ".parts"
_FILE_SUFFIXES = tuple(SUFFIXES.values())  # the flight log's formats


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
        self._snapshot_parts: dict[Path, tuple[int, Path | None]] = {}  # parts dir: (parts merged, snapshot)
        self._building: dict[Path, Future] = {}
        self._kept: dict[Path, list[Path]] = {}  # parts dir: its latest two snapshots
        self._pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="log-snapshot")
        self._names = itertools.count()
        self._listed: list[Path] = []  # the logs (files or part directories) of the last list
        self._open: tuple[Path, object] | None = None

    def entries(self) -> list[LogEntry] | None:
        """The logs, or None while a live Parquet log's snapshot is being built (ask again)."""
        out, listed = [], []
        for path in sorted(self.log_dir.glob("quadpilot-*")):
            try:
                if path.is_file() and path.suffix in _FILE_SUFFIXES:
                    st = path.stat()
                    if st.st_size == 0:
                        continue  # a CSV or ULog log before its first rows: not listed (as a live Parquet one)
                    out.append(LogEntry(path, int(st.st_mtime), st.st_size))
                elif path.is_dir() and path.name.endswith(".parquet" + _PARTS):
                    merged = path.with_name(path.name[: -len(_PARTS)])
                    if merged.exists():
                        continue  # a run just closed: its merged file is listed
                    ready, snapshot = self._snapshot(path)
                    if not ready:
                        return None
                    if snapshot is None:
                        # no rows yet: nothing to serve, so not listed (PX4 lists no log before it writes
                        # one); a 0-byte entry had MAVSDK ask for "missing chunk 0/0" until it timed out
                        continue
                    # the snapshot's own time: a listed entry never changes while the writer carries on
                    st = snapshot.stat()
                    out.append(LogEntry(snapshot, int(st.st_mtime), st.st_size))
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
            if path in keep or not (path.suffix in _FILE_SUFFIXES or path.name.endswith(_PARTS)):
                continue
            try:
                shutil.rmtree(path) if path.is_dir() else path.unlink()
            except OSError:
                pass
        self._listed = []

    def close(self) -> None:
        """Remove the snapshots."""
        self._pool.shutdown(wait=True)
        self._close_file()
        shutil.rmtree(self._snapshots, ignore_errors=True)

    def _snapshot(self, parts_dir: Path) -> tuple[bool, Path | None]:
        """(ready, the rows of ``parts_dir`` as one Parquet file, or None before the first part).

        The first list of a live log waits for its snapshot (not ready); later
        lists get the last snapshot at once while a newer one is built for the
        list after (a long log's merge outlasts MAVSDK's 5 s wait for entries).
        Each build gets a new file name and the one before is kept, so a
        download of the previous list still reads the file it was listed with.
        """
        n = len(list(parts_dir.glob("part-*.parquet")))
        done = self._snapshot_parts.get(parts_dir)
        future = self._building.get(parts_dir)
        if future is not None and future.done():
            del self._building[parts_dir]
            done = self._finish(parts_dir, future, n)
            return True, done[1]  # the rows when the build began: the answer to the list that asked for it
        if done is not None and done[0] == n:
            return True, done[1]
        if future is None:
            target = self._snapshots / f"{next(self._names)}-{parts_dir.name[: -len(_PARTS)]}"
            self._building[parts_dir] = self._pool.submit(self._build, parts_dir, target, n)
        if done is not None:
            return True, done[1]
        return False, None

    def _finish(self, parts_dir: Path, future: Future, n: int) -> tuple[int, Path | None]:
        try:
            done = future.result()
        except Exception:  # noqa: BLE001 - a failed snapshot lists the log as empty, never stops the vehicle
            done = (n, None)
        self._snapshot_parts[parts_dir] = done
        kept = self._kept.setdefault(parts_dir, [])
        if done[1] is not None:
            kept.append(done[1])
        while len(kept) > 2:
            stale = kept.pop(0)
            if self._open is not None and self._open[0] == stale:
                self._close_file()
            stale.unlink(missing_ok=True)
        return done

    @staticmethod
    def _build(parts_dir: Path, target: Path, n: int) -> tuple[int, Path | None]:
        return n, (target if merge_parts_into(parts_dir, target) else None)

    def _close_file(self) -> None:
        if self._open is not None:
            self._open[1].close()
            self._open = None
