"""The key bar: the screen's keys, wrapped onto a second line rather than cut when the terminal is narrow.

Textual's `Footer` scrolls sideways and hides what does not fit (at 80
columns with the RC override frame, the last keys).  This bar lists the same
bindings (those with ``show=True``, disabled ones dimmed) as pieces of a
`ChunkBar`, so every key stays visible.
"""

from __future__ import annotations

from rich.text import Text

from groundstation.tui.widgets import ChunkBar

__all__ = ["KeyBar", "key_chunks"]


def key_chunks(keys: list[tuple[str, str, bool]]) -> list[Text]:
    """One piece per ``(key shown, description, enabled)``: the key highlighted, then what it does."""
    chunks = []
    for key, description, enabled in keys:
        chunk = Text(no_wrap=True)
        chunk.append(key, style="bold reverse" if enabled else "dim reverse")
        chunk.append(f" {description}", style="" if enabled else "dim")
        chunks.append(chunk)
    return chunks


class KeyBar(ChunkBar):
    """The active screen's keys, from its bindings; redrawn when they change (a dialog, RC override)."""

    SEPARATOR = " "  # the keys are highlighted: one space tells the pieces apart (all of them fit 80 columns)

    def on_mount(self) -> None:
        self.screen.bindings_updated_signal.subscribe(self, self._bindings_changed)

    def on_unmount(self) -> None:
        self.screen.bindings_updated_signal.unsubscribe(self)

    def _bindings_changed(self, _screen) -> None:
        self.changed()

    def keys(self) -> list[tuple[str, str, bool]]:
        """``(key shown, description, enabled)`` of each binding shown, one per action, in binding order."""
        out, seen = [], set()
        for _node, binding, enabled, _tooltip in self.screen.active_bindings.values():
            if not binding.show or binding.action in seen:
                continue
            seen.add(binding.action)
            out.append((self.app.get_key_display(binding), binding.description, enabled))
        return out

    def chunks(self) -> list[Text]:
        if not self.is_mounted:
            return []
        return key_chunks(self.keys())
