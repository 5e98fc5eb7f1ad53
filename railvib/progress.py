"""Progress of long work on stderr: a bar on a terminal, a line per tenth of the work elsewhere."""
from __future__ import annotations

import sys


def progress_line(done: int, total: int, stream=sys.stderr, label: str = "study", what: str = "passages"):
    """``done`` of ``total`` items [-]: a bar on a terminal; a line at every tenth of the work
    elsewhere (logs, CI); ``stream`` None: quiet."""
    if stream is None:
        return
    if getattr(stream, "isatty", lambda: False)():
        k = int(30 * done / max(total, 1))
        stream.write(f"\r{label} [{'#' * k}{'.' * (30 - k)}] {done}/{total} {what}")
        if done == total:
            stream.write("\n")
    elif done == total or (done * 10) // max(total, 1) > ((done - 1) * 10) // max(total, 1):
        stream.write(f"{label}: {done}/{total} {what}\n")
    stream.flush()
