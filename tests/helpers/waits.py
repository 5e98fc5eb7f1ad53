"""Waiting in DDS tests on the event a step needs (a message seen, a file present, a diagnostic
status, a node's output line), with a generous deadline, instead of fixed sleeps: a loaded machine
(CI: 2 cores, 4 workers) only makes the wait longer, never the test wrong."""
from __future__ import annotations

import json
import os
import pathlib
import re
import sys
import threading
import time

#: how long a test waits for an event before it fails [s]: start-up of a Python node under load
#: is a few seconds; 60 s is ample and still ends a test that would hang
DEADLINE_S = 60.0


def wait_for(cond, timeout=DEADLINE_S, what="the condition", alive=(), interval=0.1):
    """Poll ``cond()`` until it returns something true, and return that. AssertionError naming
    ``what`` after ``timeout`` [s], or as soon as a process in ``alive`` has exited."""
    t0 = time.monotonic()
    t_end = t0 + timeout
    while True:
        v = cond()
        if v:
            if os.environ.get("RAILVIB_TEST_WAITS"):   # how long each wait took, on stderr
                print(f"[wait {time.monotonic() - t0:6.2f} s] {what}", file=sys.stderr)
            return v
        for p in alive:
            if p.poll() is not None:
                raise AssertionError(f"waiting for {what}: {' '.join(map(str, p.args))} exited with code "
                                     f"{p.returncode}")
        if time.monotonic() > t_end:
            raise AssertionError(f"waiting for {what}: not within {timeout:g} s")
        time.sleep(interval)


class Output:
    """Reads a child's stdout and stderr as they come (threads), so the pipes never fill; lines
    kept for ``wait_line``. ``tests.conftest.stop`` returns them for a watched process."""

    def __init__(self, proc):
        self.proc = proc
        self.out: list[str] = []
        self.err: list[str] = []
        self._threads = [threading.Thread(target=self._read, args=(s, buf), daemon=True)
                         for s, buf in ((proc.stdout, self.out), (proc.stderr, self.err)) if s is not None]
        for t in self._threads:
            t.start()
        proc.output = self

    @staticmethod
    def _read(stream, buf):
        for line in iter(stream.readline, ""):
            buf.append(line)
        stream.close()

    def text(self):
        return "".join(self.out), "".join(self.err)

    def wait_line(self, pattern, timeout=DEADLINE_S, stream="err"):
        """The first line (stderr by default) matching the regex ``pattern``: its match object."""
        rx = re.compile(pattern)
        buf = self.err if stream == "err" else self.out

        def seen():
            for line in list(buf):
                m = rx.search(line)
                if m:
                    return m
            return None
        try:
            return wait_for(seen, timeout, f"{pattern!r} from {' '.join(map(str, self.proc.args[-6:]))}",
                            alive=(self.proc,))
        except AssertionError as exc:
            if self.proc.poll() is not None:   # it exited: the line may have come with its last output
                self.join(5.0)
                m = seen()
                if m:
                    return m
            raise AssertionError(f"{exc}\n{''.join(buf)[-3000:]}") from None

    def join(self, timeout=10.0):
        for t in self._threads:
            t.join(timeout)


def watch(proc):
    """Start reading ``proc``'s output (see Output); returns the Output."""
    return Output(proc)


class EchoFile:
    """The JSON lines a ``nodes.echo`` child writes to ``path`` (a file: a pipe could fill and stall
    the echo), parsed as they grow."""

    def __init__(self, path):
        self.path = pathlib.Path(path)
        self._pos = 0
        self._part = ""
        self.lines: list[dict] = []

    def read(self) -> list[dict]:
        """Every line so far (new ones appended)."""
        if self.path.exists():
            with open(self.path) as fh:
                fh.seek(self._pos)
                data = fh.read()
                self._pos = fh.tell()
            data = self._part + data
            *full, self._part = data.split("\n")
            self.lines += [json.loads(x) for x in full if x.startswith("{")]
        return self.lines

    def mark(self) -> int:
        """The number of lines so far: pass it as ``after`` to look only at later ones."""
        return len(self.read())

    def messages(self, topic, after=0):
        return [x["msg"] for x in self.read()[after:] if x["topic"] == topic]

    def statuses(self, name, after=0):
        """Every /diagnostics status called ``name`` (in lines after the first ``after``): (level,
        message, {key: value}), oldest first."""
        return [(s["level"], s["message"], {kv["key"]: kv["value"] for kv in s["values"]})
                for m in self.messages("/diagnostics", after) for s in m["status"] if s["name"] == name]

    def last_status(self, name):
        st = self.statuses(name)
        return st[-1] if st else None

    def wait_status(self, name, pred=lambda level, msg, values: True, timeout=DEADLINE_S, what=None, alive=(),
                    after=0):
        """The first status ``name`` (in lines after the first ``after``) for which ``pred(level,
        message, values)`` holds; returns (level, message, values)."""
        def seen():
            for s in self.statuses(name, after):
                if pred(*s):
                    return s
            return None
        try:
            return wait_for(seen, timeout, what or f"a status {name!r}", alive=alive, interval=0.2)
        except AssertionError as exc:
            st = self.statuses(name)
            raise AssertionError(f"{exc}; last: {st[-1] if st else None}") from None

    def wait_messages(self, topic, n, timeout=DEADLINE_S, alive=()):
        """At least ``n`` messages on ``topic``: all of them so far."""
        try:
            return wait_for(lambda: (lambda ms: ms if len(ms) >= n else None)(self.messages(topic)), timeout,
                            f"{n} messages on {topic}", alive=alive, interval=0.2)
        except AssertionError as exc:
            raise AssertionError(f"{exc} (got {len(self.messages(topic))})") from None


def echo_to_file(env, path, *topic_names):
    """``nodes.echo`` of ``topic_names`` into ``path`` (no timeout: ``stop`` it); (process, EchoFile)."""
    from tests.conftest import start
    with open(path, "w") as fh:
        proc = start(["-m", "nodes.echo", *topic_names], env, stdout=fh)
    return proc, EchoFile(path)

