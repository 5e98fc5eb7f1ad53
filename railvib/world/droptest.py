"""A virtual drop-weight test at the world's defect (seed 001 §3), as a field team would record it.

A mass m falls from height h onto an elastomer pad on the rail head at the defect. Each hit is a
half-sine force pulse of duration T with the impulse (1 + e)·m·√(2gh) (e: the coefficient of
restitution), so its peak is P = π (1 + e) m √(2gh) / (2T). Heights vary ±10 % and durations ±5 % from
hit to hit. Bad hits, as in the field: ``double_hits`` with a rebound (a second pulse of 30 % of the
peak 30–60 ms later) and ``clipped_hits`` from too great a height (peak 1.6 × the force channel's full
scale, so the force record is flat-topped). ``rail``: ``near`` (the rail on the receivers' side, as
seed 001 hits "the rail head at the defect") or ``far``. The two rails' mobilities differ (the far
rail's waves arrive later, by up to the gauge / c_R): a passage loads both, a drop test one. Run the
test on each rail (``rail=`` overrides the world file) and average the two mobilities for the
one-point mobility of a load shared by both rails (World.point_mobility(f, "both") is its truth);
alternating rails within one record would make H1's coherence collapse (two systems in one average).

The force is sampled ideally band-limited (its analytic spectrum on the record's DFT grid:
P (π/T)(1 + e^{−iωT}) / ((π/T)² − ω²) per pulse) plus white force-channel noise, then clipped at the
force full scale. The responses are the same force through the world's point transfer from that rail
seat (Ground.point_mobility), plus microtremor, through the geophone, self-noise and the ADC, then
calibrated back to m/s as the sensor driver does (geophone input, response NOT corrected).

The CSV: ``time`` [s], ``force`` [N], one column ``<sensor_id>/<axis>`` [m/s] per receiver axis —
what ``railvib mobility DROP.csv --force-column force`` reads. A ``<stem>.truth.json`` beside it
lists the hits (time, peak, height, duration, kind).
"""
from __future__ import annotations

import dataclasses
import json
import math
import pathlib

import numpy as np
from scipy import signal

from railvib.acquisition.calibration import Calibration, ChannelCalibrator
from railvib.world.instrument import Adc, Geophone
from railvib.world.noise import Microtremor
from railvib.world.traffic import STREAM_DROP

G_M_S2 = 9.80665


@dataclasses.dataclass
class DropTestResult:
    """What was written: the CSV, its sample rate [Hz], the response columns, the hits (truth), the
    force channel's full scale [N] and the response channels' full scale [m/s]."""
    path: pathlib.Path
    fs_hz: float
    columns: list
    hits: list
    force_full_scale_n: float
    full_scale_m_s: float
    truth_path: pathlib.Path


def half_sine_spectrum(omega, peak_n: float, duration_s: float) -> np.ndarray:
    """Fourier transform ∫ P sin(πt/T) e^{−iωt} dt over 0 ≤ t ≤ T [N·s]."""
    w = np.asarray(omega, dtype=float)
    a = math.pi / duration_s
    den = a * a - w * w
    near = np.abs(den) < 1e-9 * a * a
    safe = np.where(near, 1.0, den)
    val = peak_n * a * (1 + np.exp(-1j * w * duration_s)) / safe
    return np.where(near, -0.5j * peak_n * duration_s, val)   # the limit at ω = π/T


def run_drop_test(world, out_csv, seed: int | None = None, sensor_ids: dict | None = None,
                  rail: str | None = None) -> DropTestResult:
    """Run the world file's drop-weight test; write the CSV (and its truth JSON) to ``out_csv``.

    world: a World; seed (default the world's) draws the hits and the noise; sensor_ids maps a
    receiver id to the sensor id used in the column names (default the receiver id); rail: near or
    far (default the world file's)."""
    cfg = world.cfg
    d = dict(cfg.drop)
    if rail is not None:
        if rail not in ("near", "far"):
            raise ValueError(f"rail {rail!r}: expected near or far")
        d["rail"] = rail
    seed = world.seed if seed is None else int(seed)
    rng = np.random.default_rng([seed, STREAM_DROP])
    fs = d["sample_rate_hz"]
    n_hits = d["hits"]
    kinds = ["good"] * n_hits
    order = rng.permutation(np.arange(1, n_hits)) if n_hits > 1 else np.array([0])
    for i in order[:d["double_hits"]]:
        kinds[int(i)] = "double"
    for i in order[d["double_hits"]:d["double_hits"] + d["clipped_hits"]]:
        kinds[int(i)] = "clipped"
    m, e, fsn = d["mass_kg"], d["restitution"], d["force_full_scale_n"]
    pulses, hits = [], []
    rails = [d["rail"]] * n_hits
    for k in range(n_hits):
        t = 2.0 + k * d["interval_s"] + float(rng.uniform(-0.25, 0.25)) * min(d["interval_s"] / 4, 1.0)
        h = d["height_m"] * float(rng.uniform(0.9, 1.1))
        T = d["pulse_s"] * float(rng.uniform(0.95, 1.05))
        peak = math.pi * (1 + e) * m * math.sqrt(2 * G_M_S2 * h) / (2 * T)
        if kinds[k] == "clipped":
            h *= (1.6 * fsn / peak) ** 2
            peak = 1.6 * fsn
        pulses.append((t, peak, T, rails[k]))
        if kinds[k] == "double":
            pulses.append((t + float(rng.uniform(0.03, 0.06)), 0.3 * peak, T, rails[k]))
        hits.append({"time_s": t, "peak_n": peak, "height_m": h, "pulse_s": T, "kind": kinds[k], "rail": rails[k]})
    n = int(round((2.0 + n_hits * d["interval_s"] + cfg.impulse_tail_s) * fs))
    f = np.fft.rfftfreq(n, 1.0 / fs)
    w = 2 * np.pi * f
    spec = {r: np.zeros(f.size, dtype=complex) for r in set(rails)}
    for t, peak, T, r in pulses:
        spec[r] += half_sine_spectrum(w, peak, T) * np.exp(-1j * w * t)
    for r in spec:
        spec[r] *= fs                              # DFT of the samples of a band-limited signal
    force_true = np.fft.irfft(sum(spec.values()), n)
    force = np.clip(force_true + d["force_noise_n"] * rng.standard_normal(n), -fsn, fsn)

    chans = list(world.channels)
    ground = np.zeros((len(chans), n))
    for r in spec:
        x = np.fft.irfft(spec[r], n)                # this rail's share of the force
        h, lag = world.point_impulse_response(fs, r)
        for i, c in enumerate(chans):
            ground[i] += signal.fftconvolve(x, h[c])[lag:lag + n]
    mt = Microtremor(fs, len(chans), cfg.microtremor_rms_m_s, cfg.microtremor_band_hz, cfg.microtremor_corners_hz,
                     seed, stream=STREAM_DROP)
    ground += mt.segment(0, n)
    geo = Geophone(fs, len(chans), cfg.natural_frequency_hz, cfg.damping, cfg.sensitivity_v_per_m_s)
    volts = geo(ground) + cfg.self_noise_v_rms * rng.standard_normal(ground.shape)
    adc = Adc(cfg.adc_bits, cfg.full_scale_v)
    codes = adc(volts)
    cal = Calibration(input="geophone", volts_per_count=adc.lsb_v, sensitivity=cfg.sensitivity_v_per_m_s,
                      natural_frequency_hz=cfg.natural_frequency_hz, damping=cfg.damping,
                      full_scale_counts=float(adc.code_max))
    vel = np.array([ChannelCalibrator(cal, fs)(c) for c in codes])

    ids = sensor_ids or {}
    names = [f"{ids.get(c.split('/')[0], c.split('/')[0])}/{c.split('/')[1]}" for c in chans]
    out = pathlib.Path(out_csv)
    out.parent.mkdir(parents=True, exist_ok=True)
    t = np.arange(n) / fs
    with out.open("w") as fh:
        fh.write(",".join(["time", "force"] + names) + "\n")
        np.savetxt(fh, np.column_stack([t, force, vel.T]), delimiter=",", fmt=["%.6f", "%.6g"] + ["%.6e"] * len(names))
    truth = out.with_name(out.stem + ".truth.json")
    full_scale_m_s = cfg.full_scale_v / cfg.sensitivity_v_per_m_s
    truth.write_text(json.dumps({"world": cfg.name, "file": cfg.path, "seed": seed, "sample_rate_hz": fs,
                                 "rail": d["rail"], "defect_x_m": cfg.defect.x_m, "mass_kg": m,
                                 "force_full_scale_n": fsn, "full_scale_m_s": full_scale_m_s,
                                 "hits": hits}, indent=1))
    return DropTestResult(out, fs, names, hits, fsn, full_scale_m_s, truth)
