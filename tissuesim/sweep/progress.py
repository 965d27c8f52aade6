"""A one-line progress bar of a sweep on stderr, drawn only when stderr is a terminal."""

import sys
import time


class Progress:
    """Counts of finished runs; :meth:`update` redraws the line (at most 10 times a second)."""

    def __init__(self, total: int, skipped: int, stream=None):
        self.stream = stream if stream is not None else sys.stderr
        self.shown = self.stream.isatty()
        self.total, self.skipped = total, skipped
        self.ok = self.failed = 0
        self.start = time.monotonic()
        self._drawn = 0.0

    @property
    def ran(self) -> int:
        return self.ok + self.failed

    def update(self, status: str) -> None:
        if status == "ok":
            self.ok += 1
        else:
            self.failed += 1
        now = time.monotonic()
        if self.shown and (now - self._drawn > 0.1 or self.ran + self.skipped == self.total):
            self._drawn = now
            self._draw(now)

    def _draw(self, now: float) -> None:
        done = self.ran + self.skipped
        left = self.total - done
        rate = self.ran / max(now - self.start, 1e-9)
        eta = f", {_duration(left / rate)} left" if rate > 0 and left else ""
        bar = "#" * int(30 * done / max(self.total, 1))
        failed = f", {self.failed} failed" if self.failed else ""
        end = "\n" if left == 0 else ""
        print(
            f"\rsweep [{bar:<30}] {done}/{self.total}{failed}{eta}   ",
            end=end,
            file=self.stream,
            flush=True,
        )

    def close(self) -> None:
        """End the line if it was left unfinished (a stopped sweep)."""
        if self.shown and self._drawn and self.ran + self.skipped < self.total:
            print(file=self.stream)


def _duration(seconds: float) -> str:
    if seconds < 90:
        return f"{seconds:.0f} s"
    if seconds < 5400:
        return f"{seconds / 60:.0f} min"
    return f"{seconds / 3600:.1f} h"
