"""The simulated world: passages over a true defect, heard by geophones through a ground the
predictor does not know, sample by sample.

    >>> from railvib.world import World
    >>> w = World("config/worlds/tram_line_seed.yaml", seed=1)
    >>> blk = w.read(1024)        # the next second: blk.counts, ADC codes [n_channels, 1024] of w.channels
    >>> w.truth                   # what happened (passages: vehicle, payload, speed, PPV at each receiver)

Deterministic from the seed and the start time: the samples do not depend on how they are read
(internally the world works in fixed one-second segments). Nothing long is held in memory: a
passage's response is computed when the clock reaches it and dropped when it has been read.

Per passage (see ground.py for the transfer): the true wheel/rail forces (traffic.py), anti-alias
filtered and sampled at the world's rate at each wheel's position x_j(t) = x_defect + V (t − t_j),
spread over the rail seats near the wheel, and convolved (frequency domain) with each rail seat's
transfer to each receiver axis — static load included. Then, for every channel: + microtremor +
road traffic → the geophone → + self-noise → the ADC (codes).
"""
from __future__ import annotations

import dataclasses
import json
import math
import pathlib

import numpy as np
import scipy.fft as sfft
from scipy import signal

from railvib.world.config import WorldConfig, load_world, resolve_world_path
from railvib.world.ground import Ground
from railvib.world.instrument import Adc, Geophone
from railvib.world.noise import Microtremor, RoadTraffic, self_noise
from railvib.world.traffic import Passage, Timetable, drawn_model, rail_forces

ANTI_ALIAS = 0.4        # forces are low-passed at this fraction of the world's sample rate
PRE_S = 0.25            # responses start this long before the forces that cause them [s]
MODELS = ("moving", "point", "point_two_rails")


@dataclasses.dataclass
class PassageResponse:
    """The noise-free ground velocity of one passage at every channel [m/s], from world sample i0."""
    passage: Passage
    i0: int
    v_m_s: np.ndarray            # [n_channels, n]
    model: str                   # one of MODELS (World.passage_response)
    result: object = None        # the PassageResult of the defect run

    @property
    def i1(self) -> int:
        return self.i0 + self.v_m_s.shape[1]


@dataclasses.dataclass
class Block:
    """Samples [i0, i0 + n) of the world clock: ADC codes and, for tests, the ground velocity [m/s]
    before the instrument (everything, and the passages' share alone)."""
    i0: int
    t0_s: float                  # epoch time of the first sample [s]
    fs_hz: float
    counts: np.ndarray           # [n_channels, n]
    ground_m_s: np.ndarray       # [n_channels, n]
    passages_m_s: np.ndarray     # [n_channels, n]


class World:
    """One world (a WorldConfig or a world file) with a seed; ``start_epoch_s`` overrides the file's."""

    def __init__(self, cfg, seed: int = 1, *, start_epoch_s: float | None = None, truth_path=None,
                 segment_s: float = 1.0):
        from railvib.physics import load_track
        if not isinstance(cfg, WorldConfig):
            cfg = load_world(resolve_world_path(cfg))
        if not (isinstance(seed, (int, np.integer)) and seed >= 0):
            raise ValueError(f"seed must be an integer >= 0, got {seed!r}")
        self.cfg, self.seed = cfg, int(seed)
        self.fs_hz = cfg.sample_rate_hz
        self.epoch_s = cfg.start_epoch_s if start_epoch_s is None else float(start_epoch_s)
        self.track = load_track(cfg.track)
        self.ground = Ground(cfg, self.track.sleeper_spacing_m)
        self.receivers = {r.id: r for r in cfg.receivers}
        self.channels = cfg.channels
        self._chan = [(self.receivers[c.split("/")[0]], c.split("/")[1]) for c in self.channels]
        n_ch = len(self.channels)
        self.geophone = Geophone(self.fs_hz, n_ch, cfg.natural_frequency_hz, cfg.damping, cfg.sensitivity_v_per_m_s)
        self.adc = Adc(cfg.adc_bits, cfg.full_scale_v)
        self.microtremor = Microtremor(self.fs_hz, n_ch, cfg.microtremor_rms_m_s, cfg.microtremor_band_hz,
                                       cfg.microtremor_corners_hz, self.seed)
        self.road = RoadTraffic(cfg, self.seed, self.epoch_s, self.channels)
        self.timetable = Timetable(cfg, self.seed)
        self._prepare_transfers()
        self.truth: list[dict] = []
        self._responses: dict[int, PassageResponse] = {}
        self._finished: set[int] = set()
        self._road_logged = 0
        self._seg_n = max(int(round(segment_s * self.fs_hz)), 1)
        self._k = 0
        self._buf: list[tuple] = []       # segments not yet fully read: (i0, counts, ground, passages)
        self.position = 0                 # next sample to read
        self.truth_path = None if truth_path is None else pathlib.Path(truth_path)
        if self.truth_path is not None:
            self.truth_path.parent.mkdir(parents=True, exist_ok=True)
            self.truth_path.write_text("")
        self._log({"kind": "world", "name": cfg.name, "file": cfg.path, "seed": self.seed,
                   "start_epoch_s": self.epoch_s, "sample_rate_hz": self.fs_hz, "channels": self.channels,
                   "defect": dataclasses.asdict(cfg.defect), "irregularity_class": cfg.irregularity_class,
                   "force_model": cfg.force_model, "draw_model": cfg.draw_model,
                   "rayleigh_speed_m_s": cfg.rayleigh_speed_m_s,
                   "receivers": [dataclasses.asdict(r) for r in cfg.receivers]})

    # ------------------------------------------------------------------ clock and truth
    def time_s(self, i) -> float:
        """Epoch time [s] of world sample ``i``."""
        return self.epoch_s + i / self.fs_hz

    def _log(self, rec: dict):
        self.truth.append(rec)
        if self.truth_path is not None:
            with self.truth_path.open("a") as fh:
                fh.write(json.dumps(rec) + "\n")

    def _lead_s(self, p: Passage) -> float:
        """Time from the start of a passage's force record to its first impact [s] (traffic.simulate)."""
        return (self.cfg.source_half_length_m + 1.0) / p.speed_m_s

    # ------------------------------------------------------------------ passages
    def _forces_at_samples(self, p: Passage):
        """(result, first world sample, {rail: forces [n_rows, n] at world samples}, wheel positions [n_rows, n])."""
        res, rails = rail_forces(self.cfg, p, self.seed)
        fs = self.fs_hz
        t_rel0 = p.t_impact_s - float(res.impact_time_s[0])      # world time (since start) of τ = 0
        tau_end = float(res.time_s[-1])
        n_first = int(math.ceil(t_rel0 * fs - 1e-9))
        n_last = int(math.floor((t_rel0 + tau_end) * fs + 1e-9))
        tau = np.arange(n_first, n_last + 1) / fs - t_rel0
        sos = signal.butter(8, min(ANTI_ALIAS * fs, 0.45 * res.sample_rate_hz), fs=res.sample_rate_hz, output="sos")
        out, cache = {}, {}
        for rail, rows in rails.items():
            key = id(rows)
            if key not in cache:
                lp = signal.sosfiltfilt(sos, rows, axis=1)
                cache[key] = np.array([np.interp(tau, res.time_s[:rows.shape[1]], r) for r in lp])
            out[rail] = cache[key]
        x = self.cfg.defect.x_m + p.speed_m_s * (tau[None, :] - np.asarray(res.impact_time_s, dtype=float)[:, None])
        return res, n_first, out, x

    def _source_field(self, forces: np.ndarray, x: np.ndarray) -> np.ndarray:
        """Rail-seat forces [n_sources, n] [N] of the wheel loads ``forces`` at positions ``x`` [n_rows, n]."""
        g = self.ground
        n = forces.shape[1]
        acc = np.zeros(g.n_sources * n)
        col = np.arange(n)
        for j in range(forces.shape[0]):
            tp = g.taper(x[j])
            live = tp > 0
            if not live.any():
                continue
            si, w = g.rail_seat_weights(x[j][live])
            val = (forces[j][live] * tp[live])[:, None] * w
            keep = si >= 0
            flat = si * n + col[live][:, None]
            acc += np.bincount(flat[keep], val[keep], minlength=acc.size)
        return acc.reshape(g.n_sources, n)

    def _prepare_transfers(self):
        """The rail-seat → channel transfers on the block grid (overlap-add: blocks of B samples,
        DFTs of N ≥ B + the impulse tail), up to 0.45 fs; and the point transfer from the defect."""
        fs = self.fs_hz
        self._B = int(round(2.0 * fs))
        self._lag = int(round(PRE_S * fs))
        tail = int(round((self.cfg.impulse_tail_s + 0.1) * fs))
        self._N = sfft.next_fast_len(self._B + self._lag + tail, real=True)
        f = sfft.rfftfreq(self._N, 1.0 / fs)
        self._nfu = int(np.count_nonzero(f <= 0.45 * fs))
        fu = f[:self._nfu]
        # a raised-cosine roll-off from 0.38 to 0.45 fs (the forces are low-passed at 0.4 fs): a brick-wall
        # band edge would give the impulse responses sinc tails longer than the overlap-add allows
        roll = 0.5 * (1 + np.cos(np.pi * np.clip((fu - 0.38 * fs) / (0.07 * fs), 0.0, 1.0)))
        # delayed by PRE_S: the zero-phase material damping spreads each arrival symmetrically (a
        # Poisson kernel of width ζr/c_R); the delay keeps its early half inside the DFT window
        roll = roll * np.exp(-2j * np.pi * fu * self._lag / fs)
        n_ch, n_s = len(self.channels), self.ground.n_sources
        # complex64: half the memory (8 channels x 86 rail seats x ~1900 bins x 2 rails = 21 MB); the
        # transfers' relative precision 1e-7 is that of a 24-bit ADC's full scale, far below the noise
        self._T = {rail: np.zeros((n_ch, n_s, self._nfu), dtype=np.complex64) for rail in (0, 1)}
        self._T_point = {rail: np.zeros((n_ch, self._nfu), dtype=complex) for rail in (0, 1)}
        for rid, rec in self.receivers.items():
            per_rail = self.ground.rail_transfers(fu, rec)
            point = {rail: self.ground.point_mobility(fu, rec, rail) for rail in (0, 1)}
            for a in rec.axes:
                c = self.channels.index(f"{rid}/{a}")
                for rail in (0, 1):
                    self._T[rail][c] = per_rail[rail][a] * roll[None, :]
                    self._T_point[rail][c] = point[rail][a] * roll

    def _convolve(self, fields: dict) -> np.ndarray:
        """Overlap-add of {rail: rail-seat forces [n_sources, n]} (or {("point", rail): force at the defect
        [n]}) through the transfers: velocity [n_channels, n + N − B] [m/s] from PRE_S (``_lag``
        samples) before the first force sample on."""
        B, N, nfu = self._B, self._N, self._nfu
        n = next(iter(fields.values())).shape[-1]
        out = np.zeros((len(self.channels), n + N - B))
        spec = np.zeros((len(self.channels), N // 2 + 1), dtype=complex)
        for b0 in range(0, n, B):
            spec[:, :nfu] = 0.0
            done = {}
            for rail, s in fields.items():
                blk = s[..., b0:b0 + B]
                if not np.any(blk):
                    continue
                key = id(s)
                if key not in done:
                    done[key] = sfft.rfft(blk, N, axis=-1)[..., :nfu].astype(np.complex64)
                x = done[key]
                if isinstance(rail, tuple):
                    spec[:, :nfu] += self._T_point[rail[1]] * x[None, :]
                else:
                    spec[:, :nfu] += np.einsum("csf,sf->cf", self._T[rail], x)
            m = min(N, out.shape[1] - b0)
            out[:, b0:b0 + m] += sfft.irfft(spec, N, axis=-1)[:, :m]
        return out

    def loads_response(self, loads: dict) -> np.ndarray:
        """Velocity [n_channels, n + tail] [m/s], from the first load sample on, of moving loads {rail (0 near, 1 far): (forces [n_rows, n]
        [N], positions x [n_rows, n] [m])} sampled at the world's rate (the machinery of a passage)."""
        v = self._convolve({rail: self._source_field(f, x) for rail, (f, x) in loads.items()})
        return v[:, self._lag:]

    def passage_response(self, p: Passage, model: str = "moving") -> PassageResponse:
        """The noise-free ground velocity of passage ``p`` at every channel.

        model ``moving``: the world (every wheel's force, static load included, where the wheel is);
        ``point``: the predictor's assumption — the dynamic forces (F − static, both rails, summed) all at
        the defect on the near rail, through that point's transfer mobility (what a drop-weight test on
        the near rail measures); ``point_two_rails``: each rail's dynamic force at the defect on its own
        rail (separates the moving-load error from the one-rail-mobility error)."""
        if model not in MODELS:
            raise ValueError(f"model {model!r}: expected one of {', '.join(MODELS)}")
        res, n_first, forces, x = self._forces_at_samples(p)
        if model == "moving":
            fields, made = {}, {}
            for rail, rows in forces.items():
                if id(rows) not in made:
                    made[id(rows)] = self._source_field(rows, x)
                fields[rail] = made[id(rows)]
        else:
            static = np.asarray(res.static_wheel_load_n, dtype=float)[:, None]
            dyn = {rail: (rows - static).sum(axis=0) for rail, rows in forces.items()}
            if model == "point":
                fields = {("point", 0): sum(dyn.values())}
            else:
                fields = {("point", rail): v for rail, v in dyn.items()}
        return PassageResponse(p, n_first - self._lag, self._convolve(fields), model, res)

    def _passage_ready(self, p: Passage) -> PassageResponse:
        resp = self._responses.get(p.index)
        if resp is None:
            resp = self._responses[p.index] = self.passage_response(p)
            res = resp.result
            ppv = {c: float(np.max(np.abs(resp.v_m_s[i])) * 1e3) for i, c in enumerate(self.channels)}
            cfg = self.cfg
            geo = Geophone(self.fs_hz, len(self.channels), cfg.natural_frequency_hz, cfg.damping, 1.0)(resp.v_m_s)
            ppv_geo = {c: float(np.max(np.abs(geo[i])) * 1e3) for i, c in enumerate(self.channels)}
            t0 = self.epoch_s + p.t_impact_s - float(res.impact_time_s[0])
            self._log({"kind": "passage", "index": p.index, "t_impact_s": self.epoch_s + p.t_impact_s,
                       "vehicle": p.vehicle, "payload_kg": p.payload_kg, "speed_m_s": p.speed_m_s,
                       "speed_kmh": p.speed_m_s * 3.6, "defect": dataclasses.asdict(self.cfg.defect),
                       "irregularity_class": self.cfg.irregularity_class,
                       "impact_times_s": [t0 + float(t) for t in res.impact_time_s],
                       "peak_force_n": [float(v) for v in res.peak_force_n],
                       "static_wheel_load_n": [float(v) for v in res.static_wheel_load_n],
                       "window_s": [self.time_s(resp.i0), self.time_s(resp.i1)],
                       "ppv_true_mm_s": ppv, "ppv_geophone_mm_s": ppv_geo,
                       # traffic.draw_model: the passage's drawn vehicle and track values ({} otherwise)
                       "model_draw": drawn_model(cfg, p, self.seed)[2]})
        return resp

    # ------------------------------------------------------------------ samples
    def _segment(self):
        k, n = self._k, self._seg_n
        i0 = k * n
        i1 = i0 + n
        t1 = i1 / self.fs_hz
        lead_max = (self.cfg.source_half_length_m + 1.0) / self.cfg.speed_m_s[0] + PRE_S + 1.0
        pas = np.zeros((len(self.channels), n))
        for p in self.timetable.until(t1 + lead_max):
            if p.index in self._finished:
                continue
            start = (p.t_impact_s - self._lead_s(p) - PRE_S) * self.fs_hz - 2
            if p.index not in self._responses and start >= i1:
                continue
            resp = self._passage_ready(p)
            a, b = max(resp.i0, i0), min(resp.i1, i1)
            if b > a:
                pas[:, a - i0:b - i0] += resp.v_m_s[:, a - resp.i0:b - resp.i0]
            if resp.i1 <= i1:
                self._finished.add(p.index)
                del self._responses[p.index]
        ground = pas + self.microtremor.segment(k, n)
        self.road.add(ground, i0)
        for b in self.road.bursts[self._road_logged:]:
            if b.t_start_s > self.time_s(i1):
                break
            self._log({"kind": "road", "index": b.index, "t_start_s": b.t_start_s, "duration_s": b.duration_s,
                       "peak_m_s": b.peak_m_s})
            self._road_logged += 1
        volts = self.geophone(ground) + self_noise(self.seed, k, ground.shape, self.cfg.self_noise_v_rms)
        self._buf.append((i0, self.adc(volts), ground, pas))
        self._k += 1

    def read(self, n: int) -> Block:
        """The next ``n`` samples of every channel."""
        n = int(n)
        i0 = self.position
        while not self._buf or self._buf[-1][0] + self._buf[-1][1].shape[1] < i0 + n:
            self._segment()
        parts = [[], [], []]
        for s0, c, g, p in self._buf:
            a, b = max(s0, i0), min(s0 + c.shape[1], i0 + n)
            if b > a:
                for lst, arr in zip(parts, (c, g, p)):
                    lst.append(arr[:, a - s0:b - s0])
        self.position = i0 + n
        self._buf = [s for s in self._buf if s[0] + s[1].shape[1] > self.position]
        cat = [np.concatenate(x, axis=1) if x else np.zeros((len(self.channels), 0)) for x in parts]
        return Block(i0, self.time_s(i0), self.fs_hz, *cat)

    def read_seconds(self, seconds: float) -> Block:
        return self.read(int(round(seconds * self.fs_hz)))

    def write_record_csv(self, path, seconds: float, block_s: float = 10.0) -> list:
        """The next ``seconds`` of every channel as a calibrated record (``time`` [s] from 0, then
        ``<receiver>/<axis>`` in m/s; the geophone's response not corrected, as a field logger's
        export) that ``railvib analyze`` and ``railvib invert`` read, block by block; returns the
        passages' ground truth (dicts of the truth log) of that stretch."""
        scale = self.cfg.volts_per_count / self.cfg.sensitivity_v_per_m_s
        n, step = int(round(seconds * self.fs_hz)), max(int(round(block_s * self.fs_hz)), 1)
        start = len(self.truth)
        with open(path, "w") as fh:
            fh.write(",".join(["time"] + self.channels) + "\n")
            for i0 in range(0, n, step):
                v = self.read(min(step, n - i0)).counts * scale
                t = (i0 + np.arange(v.shape[1])) / self.fs_hz
                np.savetxt(fh, np.column_stack([t, v.T]), delimiter=",",
                           fmt=["%.9f"] + ["%.7e"] * len(self.channels))
        return [r for r in self.truth[start:] if r.get("kind") == "passage"]

    # ------------------------------------------------------------------ what the predictor could measure
    def point_mobility(self, f, rail: str = "near") -> dict:
        """{channel: the true transfer mobility [(m/s)/N] from a vertical force on the rail head at the
        defect to the channel's ground/building velocity} at f [Hz]; ``rail`` near, far, or both (their
        mean: the mobility of a force shared equally by the two rails, per newton of the total)."""
        if rail not in ("near", "far", "both"):
            raise ValueError(f"rail {rail!r}: expected near, far or both")
        out = {}
        for rid, rec in self.receivers.items():
            ms = [self.ground.point_mobility(f, rec, i) for i in ((0,) if rail == "near" else (1,) if rail == "far"
                                                                  else (0, 1))]
            for a in rec.axes:
                out[f"{rid}/{a}"] = sum(m[a] for m in ms) / len(ms)
        return out

    def point_impulse_response(self, fs_hz: float, rail: str = "near", pre_s: float = PRE_S):
        """({channel: discrete impulse response h [(m/s)/N] of point_mobility at fs_hz, so that
        v = Σ_k F_k h_{n−k}}, lag): the responses start ``lag`` samples (pre_s) before the force (room
        for the small acausal part of the zero-phase material damping) and last the impulse tail plus
        the longest delay."""
        r_max = max(math.hypot(abs(r.x_m - self.cfg.defect.x_m) + 3.0, abs(r.y_m) + 1.0) for r in self.cfg.receivers)
        n = sfft.next_fast_len(int(round((pre_s + self.cfg.impulse_tail_s + r_max / self.ground.c_r + 0.2) * fs_hz)))
        f = sfft.rfftfreq(n, 1.0 / fs_hz)
        lag = int(round(pre_s * fs_hz))
        shift = np.exp(-2j * np.pi * f * lag / fs_hz)      # delay by lag: the acausal part stays in front
        mob = self.point_mobility(f, rail)
        return {c: sfft.irfft(m * shift, n) for c, m in mob.items()}, lag

    def passages(self, until_s: float) -> list[Passage]:
        """Passages with their first impact up to ``until_s`` [s after the start]."""
        return list(self.timetable.until(until_s))
