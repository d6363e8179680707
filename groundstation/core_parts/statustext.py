"""STATUSTEXT as whole texts: MAVLink 2 chunks (same ``id``, ``chunk_seq`` 0, 1, ...) joined; a text whose
last chunk never came is shown as far as it got after 2 s."""

from __future__ import annotations

__all__ = ["StatusTexts"]

_STATUSTEXT_LEN = 50
_CHUNK_TIMEOUT_S = 2.0
_MAX_PENDING_TEXTS = 16


class StatusTexts:
    """The texts being joined, by (system, component, id)."""

    def __init__(self) -> None:
        self._chunks: dict[tuple[int, int, int], tuple[float, dict[int, bytes]]] = {}

    def add(self, msg, src: tuple[int, int], now_s: float) -> str | None:
        """The whole text once ``msg`` completes one (at once for a text without ``id``), else None."""
        raw = getattr(msg, "_text_raw", None)
        if not isinstance(raw, bytes):
            raw = str(msg.text).encode("utf-8", errors="replace")
        raw = raw.split(b"\x00", 1)[0]
        text_id = int(getattr(msg, "id", 0) or 0)
        if text_id == 0:
            return raw.decode("utf-8", errors="replace")
        key = (src[0], src[1], text_id)
        if key not in self._chunks and len(self._chunks) >= _MAX_PENDING_TEXTS:
            self._chunks.pop(next(iter(self._chunks)))
        started, parts = self._chunks.setdefault(key, (now_s, {}))
        parts[int(msg.chunk_seq)] = raw
        if len(raw) < _STATUSTEXT_LEN:  # the last chunk: it holds the terminating NUL
            del self._chunks[key]
            return b"".join(parts[k] for k in sorted(parts)).decode("utf-8", errors="replace")
        return None

    def expired(self, now_s: float) -> list[str]:
        """The texts whose last chunk is overdue, as far as they got (marked ``" [...]"``); forgotten."""
        out = []
        for key, (started, parts) in list(self._chunks.items()):
            if now_s - started > _CHUNK_TIMEOUT_S:  # the last chunk never came: show what did
                del self._chunks[key]
                out.append(b"".join(parts[k] for k in sorted(parts)).decode("utf-8", errors="replace") + " [...]")
        return out
