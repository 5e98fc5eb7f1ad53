"""Progress of long work on stderr: a bar on a terminal, a line per tenth of the work elsewhere."""
from __future__ import annotations

import sys

#: the default stream: ``sys.stderr`` as it is when the line is written (not when a module was
#: imported: a test harness replaces and closes it)
STDERR = "stderr"


def progress_line(done: int, total: int, stream=STDERR, label: str = "study", what: str = "passages",
                  previous: int | None = None):
    """``done`` of ``total`` items [-]: a bar on a terminal; elsewhere (logs, CI) a line when a tenth
    of the work was passed since ``previous`` items (default done - 1); ``stream`` None: quiet."""
    if stream is None:
        return
    if isinstance(stream, str):
        stream = sys.stderr
    if getattr(stream, "isatty", lambda: False)():
        k = int(30 * done / max(total, 1))
        stream.write(f"\r{label} [{'#' * k}{'.' * (30 - k)}] {done}/{total} {what}")
        if done == total:
            stream.write("\n")
    elif done == total or (done * 10) // max(total, 1) > ((done - 1 if previous is None else previous) * 10) // max(total, 1):
        stream.write(f"{label}: {done}/{total} {what}\n")
    stream.flush()


class Progress:
    """progress_line for a loop over ``total`` items [-]: call it with each item's count (1, 2, ...);
    it draws the bar at most ``steps`` times, never misses a tenth's line and ignores counts not above
    the last drawn one. ``stream`` None: quiet."""

    def __init__(self, total: int, stream=STDERR, label: str = "study", what: str = "passages", steps: int = 200):
        self.total, self.stream, self.label, self.what = total, stream, label, what
        self.step = max(1, total // steps)
        self.last = 0

    def __call__(self, done: int) -> None:
        t = max(self.total, 1)
        done = min(done, self.total)
        if self.stream is None or done <= self.last:
            return
        if done % self.step == 0 or done == self.total or (done * 10) // t > (self.last * 10) // t:
            progress_line(done, self.total, self.stream, self.label, self.what, self.last)
            self.last = done

    def advance(self, done: int) -> None:
        """The lines calling this with every count from the last drawn one up to ``done`` would
        draw, in at most ``steps`` + 11 calls (for work that moves in batches)."""
        t = max(self.total, 1)
        done = min(done, self.total)
        if self.stream is None or done <= self.last:
            return
        first = (self.last // self.step + 1) * self.step
        marks = set(range(first, done + 1, self.step))
        marks |= {c for c in (-(-j * t // 10) for j in range(1, 11)) if self.last < c <= done}
        marks.add(done)
        for c in sorted(marks):
            self(c)
