"""``LevelLine``: a one-line ``Static`` whose text comes with a level (a CSS class: ``-ok``, ``-bad``…), redrawn
only when the text or the level changed (the signing banner, the ready line)."""

from __future__ import annotations

from typing import Any, ClassVar

from textual.widgets import Static


class LevelLine(Static):
    """Subclasses set ``LEVELS`` (every class :meth:`set_line` may add) and their DEFAULT_CSS per level."""

    LEVELS: ClassVar[tuple[str, ...]] = ()

    def __init__(self, text: str, level: str, **kwargs: Any) -> None:
        super().__init__(text, markup=False, **kwargs)
        self._shown = (text, level)
        self.add_class(level)

    def set_line(self, text: str, level: str) -> None:
        if (text, level) == self._shown:
            return
        if level != self._shown[1]:
            self.remove_class(*self.LEVELS)
            self.add_class(level)
        self._shown = (text, level)
        self.update(text)

    @property
    def text(self) -> str:
        return self._shown[0]

    @property
    def level(self) -> str:
        return self._shown[1]
