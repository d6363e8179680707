"""The resume store: finished trials, one JSON line each, appended as they finish, keyed by trial id.

An interrupted sweep (Ctrl-C, a killed process, a lost cluster) keeps every
trial that finished; rerunning the same command reads them back and flies
only the rest.  A line cut short by a hard kill is skipped (and the next
append starts on a fresh line), so the worst an interruption costs is the
trials that were in flight.  The file is locked while a study runs: two
studies writing the same directory would interleave.
"""

from __future__ import annotations

import fcntl
import json
import os
from pathlib import Path

from .trials import Trial

STORE_NAME = "trials.jsonl"


class StoreBusyError(RuntimeError):
    """Another process holds the store's lock."""


class TrialStore:
    """``DIR/trials.jsonl``: ``{"id", "study", "index", "point", "result"}`` per line.

    Parameters
    ----------
    directory : Path
        Created if missing.

    Attributes
    ----------
    skipped_lines : int
        Lines of the existing file that could not be read (cut short by a hard kill).
    """

    def __init__(self, directory: Path):
        self.directory = Path(directory)
        self.directory.mkdir(parents=True, exist_ok=True)
        self.path = self.directory / STORE_NAME
        self.skipped_lines = 0
        self._file = None

    def __enter__(self) -> TrialStore:
        self._file = open(self.path, "a+", encoding="utf-8")  # noqa: SIM115 - closed in __exit__
        try:
            fcntl.flock(self._file, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            self._file.close()
            self._file = None
            raise StoreBusyError(f"{self.path} is in use by another quad-study") from None
        self._file.seek(0, os.SEEK_END)
        if self._file.tell() > 0:
            self._file.seek(self._file.tell() - 1)
            if self._file.read(1) != "\n":  # a line cut short: start the next one on its own line
                self._file.write("\n")
                self._file.flush()
        return self

    def __exit__(self, *exc) -> None:
        if self._file is not None:
            fcntl.flock(self._file, fcntl.LOCK_UN)
            self._file.close()
            self._file = None

    def load(self) -> dict[str, dict]:
        """Every finished trial on disk: ``{trial_id: result}`` (the last line wins if an id repeats)."""
        done: dict[str, dict] = {}
        self.skipped_lines = 0
        if not self.path.exists():
            return done
        with open(self.path, encoding="utf-8") as f:
            for line in f:
                if not line.strip():
                    continue
                try:
                    row = json.loads(line)
                    done[row["id"]] = row["result"]
                except (json.JSONDecodeError, KeyError, TypeError):
                    self.skipped_lines += 1
        return done

    def append(self, trials: dict[str, Trial], rows: list[tuple[str, dict]]) -> None:
        """Write the finished ``rows`` (``(trial_id, result)``) and make them durable before returning."""
        if self._file is None:
            raise RuntimeError("TrialStore.append outside its with block")
        lines = []
        for trial_id, result in rows:
            t = trials[trial_id]
            lines.append(json.dumps({"id": trial_id, "study": t.study, "index": t.index, "point": t.coords,
                                     "result": result}, allow_nan=False))  # fmt: skip
        self._file.write("".join(line + "\n" for line in lines))
        self._file.flush()
        os.fsync(self._file.fileno())
