"""A minimal progress bar on stderr, drawn only when stderr is a terminal (logs stay clean)."""

from __future__ import annotations

import sys
import time


class progress:
    """`bar = progress(total, "label"); bar.update(); bar.close()`; silent off a terminal."""

    def __init__(self, total: int, label: str, enabled: bool = True, stream=None):
        self.stream = stream or sys.stderr
        self.enabled = enabled and total > 0 and getattr(self.stream, "isatty", lambda: False)()
        self.total, self.label, self.done = total, label, 0
        self.start = time.perf_counter()

    def update(self, n: int = 1) -> None:
        self.done = min(self.total, self.done + n)
        if self.enabled:
            frac = self.done / self.total
            bar = "#" * int(30 * frac)
            elapsed = time.perf_counter() - self.start
            self.stream.write(
                f"\r{self.label} [{bar:<30}] {self.done}/{self.total} {elapsed:5.1f}s"
            )
            self.stream.flush()

    def close(self) -> None:
        if self.enabled:
            self.stream.write("\n")
            self.stream.flush()
