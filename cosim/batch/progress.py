"""Progress of long commands: a live bar on a terminal, plain lines in a log.

On a terminal (``stream.isatty()``) tqdm draws one self-rewriting bar; in a
log, a pipe or CI each finished item is one plain line, with no ``\\r``, so
the log reads top to bottom.
"""

from __future__ import annotations

import sys
from typing import TextIO


class Progress:
    """``update(line, status)`` once per finished item; ``close()`` at the end."""

    def __init__(
        self,
        total: int,
        desc: str,
        stream: TextIO | None = None,
        initial: int = 0,
        enabled: bool = True,
        terminal_only: bool = False,
    ):
        """``terminal_only``: a bar on a terminal, and nothing at all in a log (items too many for a line each)."""
        self.stream = stream if stream is not None else sys.stderr
        self.enabled = enabled and (not terminal_only or _isatty(self.stream))
        self.live = enabled and _isatty(self.stream)
        self.total, self.count = total, initial
        self._bar = None
        if self.live:
            from tqdm import tqdm

            self._bar = tqdm(total=total, initial=initial, desc=desc, file=self.stream, dynamic_ncols=True, leave=True)

    def update(self, line: str, status: str = "") -> None:
        """One item finished: ``line`` is its log line; ``status`` the bar's short postfix."""
        self.count += 1
        if self._bar is not None:
            self._bar.set_postfix_str(status or line[:60], refresh=False)
            self._bar.update(1)
        elif self.enabled:
            print(f"[{self.count}/{self.total}] {line}", file=self.stream, flush=True)

    def write(self, line: str) -> None:
        """A message that is not an item (above the bar on a terminal)."""
        if self._bar is not None:
            self._bar.write(line, file=self.stream)
        elif self.enabled:
            print(line, file=self.stream, flush=True)

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()
            self._bar = None


def _isatty(stream) -> bool:
    try:
        return bool(stream.isatty())
    except (AttributeError, ValueError):
        return False
