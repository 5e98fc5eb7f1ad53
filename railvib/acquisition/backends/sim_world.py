"""``sim`` backend: a simulated world (railvib.world, a world file under config/worlds/) as the device.

    backend: {type: sim, world: config/worlds/tram_line_seed.yaml, seed: 1, pace: realtime}

The world delivers ADC codes of its channels ``<receiver>/<axis>`` (e.g. ``foundation/z``); the
sensors file maps them to sensors and calibrates them like any geophone on a 24-bit ADC. Fields:

- ``world``: a world file (a path relative to the sensors file or the repository, or a name in
  config/worlds/);
- ``seed`` (default 1): the world's random seed; the same seed gives the same samples;
- ``pace``: ``realtime`` (samples as the wall clock advances) or ``fast`` (as fast as the consumer
  takes them, like the file backend's replay);
- ``block_s`` (default 0.05 s): the block length per channel and poll;
- ``epoch_s``: the world clock's start (epoch seconds; default the world file's ``start_epoch_s``);
- ``duration_s``: end after this much world time (the backend then reports ``finished``; default
  endless);
- ``truth_path``: where the ground truth goes as JSON lines (default: when the world file says
  ``truth_log: true``, ``bags/sim_truth/<world>_seed<seed>.jsonl`` in the repository).

With the driver's ``state_path`` (as a file replay) a restarted driver continues the world where
it stopped (:meth:`seek`: the world's samples up to there computed again and passed over, the same
samples as before), so that its stream continues its clock instead of starting the world again at
its epoch.

A passage's response is computed before the world clock reaches it (about one second of CPU for a
tram). In real-time pace a producer thread keeps ``LOOKAHEAD_S`` of samples ready, so that the
blocks keep arriving on time while it computes (the physics kernel holds the GIL for ~0.2 s of it).
"""
from __future__ import annotations

import collections
import pathlib
import threading
import time

from railvib.acquisition.backends.base import Backend, RawBlock
from railvib.config import CONFIG_DIR


LOOKAHEAD_S = 3.0      # real-time pace: samples generated this far ahead of the wall clock [s]


class SimWorldBackend(Backend):
    FIELDS = ("type", "world", "seed", "pace", "block_s", "epoch_s", "duration_s", "truth_path")

    def __init__(self, world, seed: int = 1, pace: str = "realtime", block_s: float = 0.05, epoch_s=None,
                 duration_s=None, truth_path=None, channels=None, clock=time.monotonic):
        super().__init__()
        if pace not in ("realtime", "fast"):
            raise ValueError(f"pace {pace!r}: expected realtime or fast")
        self.world_ref, self.seed, self.pace, self.block_s = world, int(seed), pace, float(block_s)
        self.epoch_s, self.duration_s, self.truth_path = epoch_s, duration_s, truth_path
        self.channels = None if channels is None else list(channels)
        self._clock = clock
        self.world = None
        self._pos0 = 0

    def start(self):
        from railvib.world import World, load_world, resolve_world_path
        cfg = load_world(resolve_world_path(self.world_ref))
        truth = self.truth_path
        if truth is None and cfg.truth_log:
            truth = CONFIG_DIR.parent / "bags" / "sim_truth" / f"{cfg.name}_seed{self.seed}.jsonl"
        self.world = World(cfg, self.seed, start_epoch_s=self.epoch_s, truth_path=truth)
        chans = self.world.channels
        self._rows = [chans.index(c) for c in (self.channels or chans)]
        self._names = [chans[i] for i in self._rows]
        self.fs_hz = self.world.fs_hz
        self._n_block = max(1, int(round(self.block_s * self.fs_hz)))
        self._n_end = None if self.duration_s is None else int(round(float(self.duration_s) * self.fs_hz))
        self.counters.notes.update({"world": cfg.name, "seed": self.seed, "sample_rate_hz": self.fs_hz,
                                    "truth_path": "" if truth is None else str(truth)})
        self._wall0 = self._clock()
        self._pos0 = self.world.position
        self._queue = collections.deque()
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._error = None
        self._thread = None
        if self.pace == "realtime":
            self._thread = threading.Thread(target=self._produce, name="sim-world", daemon=True)
            self._thread.start()

    def identity(self) -> dict:
        """What a saved position is valid for (the driver's state file): world, seed, epoch, rate."""
        return {"world": str(self.world.cfg.path), "seed": self.seed, "epoch_s": self.world.epoch_s,
                "sample_rate_hz": self.fs_hz}

    def seek(self, stamp_s: float) -> None:
        """Continue the world at ``stamp_s`` [s, epoch] (a restarted driver's saved position): its samples
        before it computed again and passed over, the same as the first run's."""
        if self._thread is not None:
            self._stop.set()
            self._thread.join(timeout=30.0)
        w = self.world
        target = int(round((stamp_s - w.epoch_s) * self.fs_hz))
        if self._n_end is not None:
            target = min(target, self._n_end)
        step = int(10 * self.fs_hz)
        while w.position < target:
            w.read(min(step, target - w.position))
        self.counters.notes["resumed_at_world_s"] = round(w.position / self.fs_hz, 6)
        self._queue.clear()
        self._wall0, self._pos0 = self._clock(), w.position
        if self.pace == "realtime":
            self._stop = threading.Event()
            self._thread = threading.Thread(target=self._produce, name="sim-world", daemon=True)
            self._thread.start()

    def _due(self) -> float:
        """World samples (index) that should have been delivered by now."""
        if self.pace == "fast":
            return float("inf")
        return self._pos0 + (self._clock() - self._wall0) * self.fs_hz

    def _next_block(self):
        """The next block of the world (None at the end of duration_s)."""
        w = self.world
        n = self._n_block if self._n_end is None else min(self._n_block, self._n_end - w.position)
        return w.read(n) if n > 0 else None

    def _produce(self):
        """Real-time pace: keep LOOKAHEAD_S of blocks ready in the queue."""
        try:
            while not self._stop.is_set():
                if self.world.position - self._due() > LOOKAHEAD_S * self.fs_hz:
                    time.sleep(min(self.block_s, 0.05))
                    continue
                blk = self._next_block()
                with self._lock:
                    self._queue.append(blk)
                if blk is None:
                    return
        except Exception as exc:  # noqa: BLE001 - reported by poll() in the driver's thread
            self._error = exc

    def _blocks(self, blk) -> list[RawBlock]:
        self.counters.packets += 1
        return [RawBlock(name, blk.t0_s, blk.fs_hz, blk.counts[row]) for row, name in zip(self._rows, self._names)]

    def poll(self, timeout_s: float) -> list[RawBlock]:
        out = []
        if self.pace == "fast":
            for _ in range(200):                    # blocks per poll, as the file backend
                blk = None if self.finished else self._next_block()
                if blk is None:
                    self.finished = True
                    break
                out += self._blocks(blk)
            return out
        if timeout_s > 0:
            time.sleep(min(timeout_s, self.block_s))
        if self._error is not None:
            self.counters.last_error = f"world: {self._error}"
            raise RuntimeError(f"sim backend: the world failed: {self._error}") from self._error
        due = self._due()
        with self._lock:
            while self._queue:
                blk = self._queue[0]
                if blk is None:
                    self.finished = True
                    self._queue.popleft()
                    break
                if blk.i0 + blk.counts.shape[1] > due:
                    break
                out += self._blocks(self._queue.popleft())
        return out

    def stop(self):
        if self._thread is not None:
            self._stop.set()
            self._thread.join(timeout=5.0)

    def truth(self) -> list[dict]:
        """The ground truth so far (passages, road bursts)."""
        return [] if self.world is None else list(self.world.truth)


def world_channels(world_ref, base_dir=None) -> tuple[pathlib.Path, list[str]]:
    """(world file, its channels) — for validating a sensors file; ConfigError from the world file."""
    from railvib.world import load_world, resolve_world_path
    path = resolve_world_path(world_ref, base_dir)
    return path, load_world(path).channels
