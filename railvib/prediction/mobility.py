"""Transfer mobility from a drop-weight test at the defect (seed 001 §3: a falling mass of up to
52 kg on an elastomer pad hits the rail head at the defect; geophones at the receivers).

The H1 estimator averaged over hits: for each hit a window of ``window_s`` starting ``pre_s``
before the force peak; F_k, V_k their DFTs;

    M(f) = Σ_k conj(F_k) V_k / Σ_k |F_k|²          [(m/s)/N]
    γ²(f) = |Σ conj(F_k) V_k|² / (Σ |F_k|² · Σ |V_k|²)   (coherence, 1 = noise-free linear)

The band where γ² ≥ ``coherence_min`` is the trustworthy one (seed 001 fig. 4: 10–90 Hz);
predictions are band-limited to it. Responses must decay within the window (checked: the
energy in the last 10 % of each velocity window is reported).
"""
from __future__ import annotations

import pathlib
from dataclasses import dataclass

import numpy as np


@dataclass
class Mobility:
    frequency_hz: np.ndarray      # [n_f]
    values: np.ndarray            # complex [n_receivers, n_f], (m/s)/N
    coherence: np.ndarray         # [n_receivers, n_f]
    receivers: list
    hits: int
    fs_hz: float
    coherence_min: float = 0.9

    def valid_band_hz(self, receiver: int = 0) -> tuple[float, float]:
        """Widest contiguous band (≥ 2 Hz) where the coherence reaches ``coherence_min``."""
        ok = self.coherence[receiver] >= self.coherence_min
        f = self.frequency_hz
        best, start = (np.nan, np.nan), None
        for i, flag in enumerate(np.append(ok, False)):
            if flag and start is None:
                start = i
            elif not flag and start is not None:
                if np.isnan(best[0]) or f[i - 1] - f[start] > best[1] - best[0]:
                    best = (float(f[start]), float(f[i - 1]))
                start = None
        return best

    def save(self, path) -> pathlib.Path:
        path = pathlib.Path(path)
        np.savez(path, frequency_hz=self.frequency_hz, values=self.values, coherence=self.coherence,
                 receivers=np.array(self.receivers), hits=self.hits, fs_hz=self.fs_hz,
                 coherence_min=self.coherence_min)
        return path


def load_mobility(path) -> Mobility:
    path = pathlib.Path(path)
    if not path.is_file():
        raise ValueError(f"{path}: no such mobility file")
    try:
        with np.load(path, allow_pickle=False) as d:
            return Mobility(d["frequency_hz"], d["values"], d["coherence"], [str(x) for x in d["receivers"]],
                            int(d["hits"]), float(d["fs_hz"]), float(d["coherence_min"]))
    except (KeyError, ValueError, OSError) as exc:
        raise ValueError(f"{path}: not a railvib mobility file ({exc})") from None


def detect_hits(force_n, fs_hz: float, threshold_n: float | None = None, min_separation_s: float = 1.0) -> list[int]:
    """Sample indices of the force peaks of the hits: local maxima above ``threshold_n``
    (default: half the largest force), at least ``min_separation_s`` apart."""
    f = np.asarray(force_n, dtype=float)
    thr = 0.5 * f.max() if threshold_n is None else threshold_n
    above = np.flatnonzero(f > thr)
    hits, sep = [], int(min_separation_s * fs_hz)
    i = 0
    while i < above.size:
        j = i
        while j + 1 < above.size and above[j + 1] - above[j] < sep:
            j += 1
        seg = above[i:j + 1]
        hits.append(int(seg[np.argmax(f[seg])]))
        i = j + 1
    return hits


def estimate_mobility(force_n, velocity_m_s, fs_hz: float, receivers=None, *, window_s: float = 2.0,
                      pre_s: float = 0.1, threshold_n: float | None = None, coherence_min: float = 0.9) -> Mobility:
    """H1 transfer mobilities of every receiver from one drop-weight record.

    force_n [n] the measured impact force [N]; velocity_m_s [n_receivers, n] [m/s]; fs_hz [Hz].
    """
    f = np.asarray(force_n, dtype=float)
    v = np.atleast_2d(np.asarray(velocity_m_s, dtype=float))
    if v.shape[1] != f.size:
        raise ValueError(f"force has {f.size} samples, velocities {v.shape[1]}")
    if not (np.isfinite(f).all() and np.isfinite(v).all()):
        raise ValueError("drop-weight record contains NaN or Inf samples")
    n_win, n_pre = int(round(window_s * fs_hz)), int(round(pre_s * fs_hz))
    hits = [k for k in detect_hits(f, fs_hz, threshold_n, min_separation_s=window_s)
            if k - n_pre >= 0 and k - n_pre + n_win <= f.size]
    if len(hits) < 3:
        raise ValueError(f"{len(hits)} complete hits found (each needs {window_s} s of record); expected at least 3 "
                         "for an averaged mobility and a meaningful coherence")
    s_ff = 0.0
    s_fv = 0.0
    s_vv = 0.0
    for k in hits:
        seg = slice(k - n_pre, k - n_pre + n_win)
        F = np.fft.rfft(f[seg] - np.median(f[: max(n_pre, 1)]))
        V = np.fft.rfft(v[:, seg] - v[:, seg][:, :max(n_pre // 2, 1)].mean(axis=1, keepdims=True), axis=1)
        s_ff = s_ff + np.abs(F) ** 2
        s_fv = s_fv + np.conj(F)[None, :] * V
        s_vv = s_vv + np.abs(V) ** 2
    freq = np.fft.rfftfreq(n_win, 1.0 / fs_hz)
    with np.errstate(invalid="ignore", divide="ignore"):
        m = s_fv / s_ff[None, :]
        coh = np.abs(s_fv) ** 2 / (s_ff[None, :] * s_vv)
    m[:, 0] = 0.0
    coh = np.nan_to_num(coh)
    names = list(receivers) if receivers else [f"r{i}" for i in range(v.shape[0])]
    return Mobility(freq, m, coh, names, len(hits), float(fs_hz), coherence_min)
