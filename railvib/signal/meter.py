"""Streaming vibration metrics: KB_F(t) and KB_FTm (DIN 4150-2), PPV and dominant frequency
(DIN 4150-3), the FTA velocity level — for any chunking of the record.

One workhorse, :class:`VibrationMeter`, carries every filter and tracker state from chunk to
chunk, so feeding a record in chunks of any size (one sample to minutes) gives the same numbers
as feeding it whole (to rounding; tested to 1e-9 relative). :func:`analyze_record` is the batch
front end. Channels are processed together as rows of a 2-D array ``[n_channels, n_samples]``.

Definitions (see railvib.standards):
- KB(t) = DIN 45669-1 chain applied to v in mm/s; KB_F² obeys the exact discrete form of
  τ dy/dt = KB² − y with a zero-order hold: y[n] = a·y[n−1] + (1 − a)·KB²[n], a = exp(−1/(fs τ)).
- Cycle i holds samples [i·N_c, (i+1)·N_c) from the first sample, N_c = 30 s · fs (rounded).
- PPV = max |v|; the dominant frequency by zero crossings is 1 / (2 (t₊ − t₋)) where t₋, t₊ are
  the linearly interpolated zero crossings just before and just after the peak sample.
- VdB: 1 s moving-window r.m.s. (boxcar), maximum over every complete window.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numba import njit
from scipy import signal

from railvib.standards import din4150_2, din45669_1, fta

_NAN = math.nan


@dataclass
class PeakTracker:
    """Largest |v| so far and the zero crossings around it (sample-index units, float)."""
    n_channels: int
    peak: np.ndarray = None          # |v| max [m/s]
    peak_index: np.ndarray = None    # global sample index of the peak
    cross_before: np.ndarray = None  # interpolated crossing just before the peak (NaN: none)
    cross_after: np.ndarray = None   # interpolated crossing just after the peak (NaN: pending)

    def __post_init__(self):
        n = self.n_channels
        self.peak = np.full(n, -1.0)
        self.peak_index = np.full(n, -1, dtype=np.int64)
        self.cross_before = np.full(n, _NAN)
        self.cross_after = np.full(n, _NAN)

    def frequency_hz(self, fs_hz: float) -> np.ndarray:
        """1 / (2 half-period) [Hz]; with one crossing missing (record edge), 1 / (4 quarter-period)."""
        half = self.cross_after - self.cross_before
        quarter = np.where(np.isnan(self.cross_before), self.cross_after - self.peak_index,
                           self.peak_index - self.cross_before)
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.where(half > 0, fs_hz / (2.0 * half),
                            np.where(quarter > 0, fs_hz / (4.0 * quarter), _NAN))


@dataclass
class ChannelResult:
    """Metrics of one channel over everything fed so far (SI, KB dimensionless)."""
    name: str
    duration_s: float
    ppv_m_s: float
    peak_time_s: float
    dominant_frequency_hz: float
    frequency_method: str
    kb_f_now: float
    kb_fmax: float
    kb_fmax_time_s: float
    cycle_maxima: list = field(default_factory=list)   # KB_FTi of complete cycles
    kb_ftm: float = _NAN
    vdb_max: float = _NAN
    kb_indicative: bool = False   # KB from the indicative chain (fs < 200 Hz): din45669_1.INDICATIVE_NOTE
    ppv_filter: str = "unfiltered"  # what the velocity went through before PPV (VibrationMeter.ppv_filter)

    @property
    def ppv_mm_s(self) -> float:
        return self.ppv_m_s * 1e3


class VibrationMeter:
    """Streaming metrics of several velocity channels sampled together.

    Parameters
    ----------
    fs_hz : sample rate [Hz], at least 200 Hz.
    channels : channel names (one row of the fed arrays each).
    t0_s : time of the first sample [s] (sample clock); times in results are t0_s + index / fs.
    ppv_highpass_hz : optional Butterworth (2-pole) high-pass applied before PPV, dominant
        frequency and VdB [Hz]; None leaves the velocity as it is.
    ppv_band_limit : PPV, dominant frequency and VdB taken after the DIN 45669-1 band limitation
        1–80 Hz (as some implementations of DIN 4150-3 do); False (default): the velocity as
        measured. :attr:`ppv_filter` says which, and every result carries it.
    vector_groups : channel-name tuples of triaxial sensors, e.g. [("x", "y", "z")]: for each the peak
        vector sum max sqrt(vx² + vy² + vz²) of the same samples [m/s] (:attr:`pvs_m_s`).
    allow_low_rate : below 200 Hz the DIN 45669-1 chain cannot be applied; with True the meter
        still gives PPV, frequency and VdB and reports every KB value as NaN (``kb_valid`` False),
        with False (default) such a rate is an error.
    indicative_kb : with ``allow_low_rate``, from 50 Hz to 200 Hz the KB values are computed with
        :func:`din45669_1.indicative_weighting_sos` instead of NaN; ``kb_indicative`` is then True
        and every output must carry :data:`din45669_1.INDICATIVE_NOTE`.
    """

    def __init__(self, fs_hz: float, channels, t0_s: float = 0.0, ppv_highpass_hz: float | None = None,
                 allow_low_rate: bool = False, vector_groups=(), indicative_kb: bool = False,
                 ppv_band_limit: bool = False):
        self.fs_hz = float(fs_hz)
        if not (self.fs_hz > 0) or not math.isfinite(self.fs_hz):
            raise ValueError(f"sample rate {fs_hz}: expected a positive number of Hz")
        low = self.fs_hz < din45669_1.MIN_SAMPLE_RATE_HZ
        self.kb_indicative = (low and allow_low_rate and indicative_kb
                              and self.fs_hz >= din45669_1.MIN_INDICATIVE_RATE_HZ)
        self.kb_valid = not low or not allow_low_rate or self.kb_indicative
        if self.kb_indicative:
            self.sos = din45669_1.indicative_weighting_sos(self.fs_hz)
        else:
            self.sos = din45669_1.weighting_sos(self.fs_hz) if self.kb_valid else np.zeros((0, 6))
        self.channels = list(channels)
        n = len(self.channels)
        if n == 0:
            raise ValueError("no channels")
        self.t0_s = float(t0_s)
        self.n_seen = 0
        self._a = math.exp(-1.0 / (self.fs_hz * din4150_2.TAU_S))
        ppv_sections, what = [], []
        if ppv_band_limit:
            ppv_sections.append(din45669_1.band_limit_sos(self.fs_hz, "building"))
            what.append(f"band-limited {din45669_1.F_U_HZ:g}–{din45669_1.F_O_HZ:g} Hz (DIN 45669-1)")
        if ppv_highpass_hz:
            ppv_sections.append(din45669_1.butterworth_highpass_sos(ppv_highpass_hz, self.fs_hz))
            what.append(f"high-passed at {ppv_highpass_hz:g} Hz")
        self._hp_sos = np.vstack(ppv_sections) if ppv_sections else np.zeros((0, 6))
        self.ppv_filter = ", ".join(what) or "unfiltered"
        # every state of the kernel in three arrays, channels the last (contiguous) axis
        self._all_sos = np.ascontiguousarray(np.concatenate([self.sos, self._hp_sos]))
        self._z = np.zeros((self._all_sos.shape[0], 2, n))     # biquad states: KB chain, then high-pass
        self._f = np.zeros((_NF, n))                           # float states, rows _F_*
        self._ix = np.full((3, n), -1, dtype=np.int64)         # KB_Fmax index, peak index (record, interval)
        self._kbf2 = self._f[_F_KBF2]                          # KB_F² now
        self._kbmax2 = self._f[_F_KBMAX2]                      # KB_Fmax²
        self.kb_fmax_index = self._ix[0]
        self._ikbmax2 = self._f[_F_IKBMAX2]                    # KB_Fmax² of the current interval
        self._seg_len = 1                                      # per-segment maxima of the last feed
        self._seg = np.zeros((2, 0, n))                        # [KB_F², |v|] maxima per segment
        self._cycle_len = int(round(din4150_2.CYCLE_S * self.fs_hz))
        self._cycle_max2 = self._f[_F_CYC2]
        self._cycle_valid = True
        self.cycle_maxima: list[np.ndarray] = []       # one array [n] per complete cycle
        # peak trackers: row 0 the whole record, row 1 the current interval
        self._trk_peak = self._f[_F_PEAK:_F_PEAK + 2]
        self._trk_peak[:] = -1.0
        self._trk_index = self._ix[1:3]
        self._trk_before = self._f[_F_BEFORE:_F_BEFORE + 2]
        self._trk_after = self._f[_F_AFTER:_F_AFTER + 2]
        self._trk_before[:] = _NAN
        self._trk_after[:] = _NAN
        self._prev_v = self._f[_F_PREV]                        # last sample (for crossings across chunks)
        self._has_prev = False
        self._last_cross = self._f[_F_LAST_CROSS]
        self._last_cross[:] = _NAN
        win = int(round(fta.RMS_WINDOW_S * self.fs_hz))
        self._ring = np.zeros((win, n))                # last second of v² [sample, channel]
        self._ring_pos = np.zeros(2, dtype=np.int64)   # write position, samples filled
        self.vms2_max = self._f[_F_VMS2]               # max mean-square over complete 1 s windows
        self.vms2_max[:] = _NAN
        self.vector_groups = [tuple(g) for g in vector_groups]
        idx = {c: i for i, c in enumerate(self.channels)}
        for g in self.vector_groups:
            if len(g) < 2 or any(c not in idx for c in g):
                raise ValueError(f"vector group {g}: expected two or more of the channels {self.channels}")
        self._groups = [[idx[c] for c in g] for g in self.vector_groups]
        self._pvs2 = np.zeros(len(self._groups))
        self._work = np.zeros((3, _TILE + 1, n))       # the kernel's scratch

    # ------------------------------------------------------------------------------------------
    def feed(self, v_m_s, check: bool = True, segment: int = 0) -> None:
        """Add the next samples, shape [n_channels, n] (or [n] for one channel) [m/s].

        ``check=False`` skips the NaN/Inf test for callers that have made it already.
        ``segment``: with n a multiple of it, :attr:`segment_kb_fmax` and :attr:`segment_peak` give
        the KB_Fmax and max |v| of every ``segment`` samples (one per chunk, when chunks are fed in
        a block); 0 means one segment, the whole feed.
        """
        v = np.asarray(v_m_s)
        if v.dtype not in (np.float64, np.float32):  # float32 is widened (exactly) in the kernel
            v = v.astype(np.float64)
        if v.ndim == 1:
            v = v[None, :]
        if v.shape[0] != len(self.channels):
            raise ValueError(f"chunk has {v.shape[0]} channels, meter has {len(self.channels)}")
        n = v.shape[1]
        if n == 0:
            return
        if check and not (_all_finite(v) if v.size <= _SMALL else np.isfinite(v).all()):
            ch, k = np.argwhere(~np.isfinite(v))[0]
            raise ValueError(f"channel {self.channels[ch]!r}: sample {self.n_seen + k} "
                             f"(t = {self.t0_s + (self.n_seen + k) / self.fs_hz:.6f} s) is {v[ch, k]}")
        for k, g in enumerate(self._groups):  # peak vector sum (unfiltered velocity, as the PPV)
            s2 = np.square(v[g[0]], dtype=np.float64)
            for ch in g[1:]:          # row after row, as np.sum(..., axis=0) adds them
                s2 += np.square(v[ch], dtype=np.float64)
            self._pvs2[k] = max(self._pvs2[k], float(np.max(s2)))
        seg_len = segment or n
        if n % seg_len:
            raise ValueError(f"{n} samples are not a whole number of segments of {seg_len}")
        self._seg_len = seg_len
        self._seg = np.zeros((2, n // seg_len, len(self.channels)))
        pos = 0
        while pos < n:  # split at the 30 s cycle boundaries
            in_cycle = self._cycle_len - (self.n_seen % self._cycle_len)
            seg = min(in_cycle, n - pos)
            self._run(v[:, pos:pos + seg], pos)
            pos += seg
            if seg == in_cycle:
                if self._cycle_valid:
                    self.cycle_maxima.append(np.sqrt(self._cycle_max2))
                self._cycle_max2[:] = 0.0
                self._cycle_valid = True

    def _run(self, v, offset=0):
        _meter_kernel(v, self.n_seen, self._has_prev, offset, self._seg_len, self._a, self._all_sos,
                      self.sos.shape[0], self._z, self._f, self._ix, self._ring, self._ring_pos, self._seg,
                      self._work)
        self.n_seen += v.shape[1]
        self._has_prev = True

    def skip(self, n_samples: int) -> None:
        """Account for ``n_samples`` missing samples (a gap): filters restart, the cycle is void."""
        if n_samples <= 0:
            return
        self._z[:] = 0.0
        self._kbf2[:] = 0.0
        self._prev_v[:] = 0.0
        self._has_prev = False
        self._last_cross[:] = _NAN
        self._ring[:] = 0.0
        self._f[_F_RING_SUM] = 0.0
        self._f[_F_RING_ACC] = 0.0
        self._ring_pos[:] = 0
        end = self.n_seen + n_samples
        if end // self._cycle_len > self.n_seen // self._cycle_len:  # the gap left the cycle
            self._cycle_max2[:] = 0.0
        # a cycle that lost samples is void; a gap ending on a boundary leaves the next one whole
        self._cycle_valid = end % self._cycle_len == 0
        self.n_seen = end

    @property
    def pvs_m_s(self) -> dict:
        """Peak vector sum of each vector group [m/s], keyed by the group's channel names joined with '+'."""
        return {"+".join(g): float(np.sqrt(x)) for g, x in zip(self.vector_groups, self._pvs2)}

    @property
    def segment_kb_fmax(self) -> np.ndarray:
        """KB_Fmax of every segment of the last feed [n_segments, n_channels] (NaN without KB)."""
        return np.sqrt(self._seg[0]) if self.kb_valid else np.full(self._seg[0].shape, _NAN)

    @property
    def segment_peak(self) -> np.ndarray:
        """max |v| of every segment of the last feed [n_segments, n_channels] [m/s] (before any high-pass)."""
        return self._seg[1]

    @property
    def kb_f_now(self) -> np.ndarray:
        return np.sqrt(self._kbf2) if self.kb_valid else np.full(len(self.channels), _NAN)

    @property
    def kb_fmax(self) -> np.ndarray:
        return np.sqrt(self._kbmax2)

    def _tracker(self, k) -> PeakTracker:
        tr = PeakTracker(len(self.channels))
        tr.peak, tr.peak_index = self._trk_peak[k].copy(), self._trk_index[k].copy()
        tr.cross_before, tr.cross_after = self._trk_before[k].copy(), self._trk_after[k].copy()
        return tr

    @property
    def record(self) -> PeakTracker:
        return self._tracker(0)

    # ------------------------------------------------------------------------------------------
    def time_of(self, index) -> np.ndarray:
        return self.t0_s + np.asarray(index, dtype=float) / self.fs_hz

    def results(self, tracker: PeakTracker | None = None) -> dict[str, ChannelResult]:
        """Metrics of every channel for everything fed so far (the running cycle is not counted)."""
        tr = tracker or self.record
        freq = tr.frequency_hz(self.fs_hz)
        cyc = np.array(self.cycle_maxima) if self.cycle_maxima else np.zeros((0, len(self.channels)))
        out = {}
        for i, name in enumerate(self.channels):
            maxima = [float(x) for x in cyc[:, i]] if self.kb_valid else []
            out[name] = ChannelResult(
                name=name, duration_s=self.n_seen / self.fs_hz,
                ppv_m_s=float(max(tr.peak[i], 0.0)),
                peak_time_s=float(self.time_of(tr.peak_index[i])) if tr.peak_index[i] >= 0 else _NAN,
                dominant_frequency_hz=float(freq[i]), frequency_method="zero_crossings",
                kb_f_now=float(math.sqrt(self._kbf2[i])) if self.kb_valid else _NAN,
                kb_fmax=float(math.sqrt(self._kbmax2[i])) if self.kb_valid else _NAN,
                kb_fmax_time_s=(float(self.time_of(self.kb_fmax_index[i]))
                                if self.kb_fmax_index[i] >= 0 and self.kb_valid else _NAN),
                cycle_maxima=maxima, kb_ftm=din4150_2.kb_ftm(maxima),
                vdb_max=float(fta.vdb(math.sqrt(self.vms2_max[i]))) if np.isfinite(self.vms2_max[i]) else _NAN,
                kb_indicative=self.kb_indicative, ppv_filter=self.ppv_filter,
            )
        return out

    def take_interval(self) -> tuple[dict[str, ChannelResult], np.ndarray]:
        """Results of the interval since the last call (PPV, frequency) and its KB_Fmax; resets it."""
        res = self.results(self._tracker(1))
        kb = np.sqrt(self._ikbmax2) if self.kb_valid else np.full(len(self.channels), _NAN)
        self._trk_peak[1], self._trk_index[1] = -1.0, -1
        self._trk_before[1], self._trk_after[1] = _NAN, _NAN
        self._ikbmax2[:] = 0.0
        return res, kb


#: largest block the batch front end feeds at once (bounds memory; results do not depend on it)
BATCH_BLOCK = 1 << 13


def analyze_record(v_m_s, fs_hz: float, channels=None, t0_s: float = 0.0,
                   ppv_highpass_hz: float | None = None, vector_groups=(),
                   allow_low_rate: bool = False, indicative_kb: bool = False,
                   ppv_band_limit: bool = False) -> dict[str, ChannelResult]:
    """Batch metrics of a whole record ``v_m_s`` [n_channels, n] (or [n]) in m/s.

    With ``vector_groups`` the peak vector sums are in ``results["_pvs"]`` ({group: m/s}).
    """
    v = np.atleast_2d(np.asarray(v_m_s))
    names = channels or [f"ch{i}" for i in range(v.shape[0])]
    meter = VibrationMeter(fs_hz, names, t0_s, ppv_highpass_hz, vector_groups=vector_groups,
                           allow_low_rate=allow_low_rate, indicative_kb=indicative_kb,
                           ppv_band_limit=ppv_band_limit)
    for i in range(0, v.shape[1], BATCH_BLOCK):
        meter.feed(v[:, i:i + BATCH_BLOCK])
    res = meter.results()
    if vector_groups:
        res["_pvs"] = meter.pvs_m_s
    return res


def spectrum_dominant_frequency(v_m_s, fs_hz: float, f_min_hz: float = 1.0, f_max_hz: float = 100.0,
                                pad_s: float = 0.5) -> float:
    """Dominant frequency of an event from its amplitude spectrum [Hz].

    The event is the span where |v| exceeds 10 % of its peak, padded by ``pad_s`` each side;
    a Hann window is applied and the largest spectral line between f_min and f_max is returned.
    """
    v = np.asarray(v_m_s, dtype=np.float64)
    a = np.abs(v)
    above = np.flatnonzero(a >= 0.1 * a.max()) if a.size and a.max() > 0 else np.array([], int)
    if above.size == 0:
        return _NAN
    pad = int(pad_s * fs_hz)
    seg = v[max(0, above[0] - pad):above[-1] + pad + 1]
    seg = (seg - seg.mean()) * np.hanning(seg.size)
    nfft = max(seg.size, int(4 * fs_hz))  # zero-pad to a 0.25 Hz grid at least
    spec = np.abs(np.fft.rfft(seg, nfft))
    f = np.fft.rfftfreq(nfft, 1.0 / fs_hz)
    band = (f >= f_min_hz) & (f <= min(f_max_hz, fs_hz / 2))
    if not band.any():
        return _NAN
    return float(f[band][np.argmax(spec[band])])


# rows of VibrationMeter._f, the kernel's float state [row, channel]
(_F_KBF2, _F_KBMAX2, _F_CYC2, _F_IKBMAX2, _F_PREV, _F_LAST_CROSS, _F_PEAK, _F_PEAK1, _F_BEFORE, _F_BEFORE1,
 _F_AFTER, _F_AFTER1, _F_RING_SUM, _F_VMS2, _F_RING_ACC) = range(15)
_NF = 15
#: samples per tile of the kernel (its scratch, 2–3 × tile × channels, stays in the L1 cache)
_TILE = 64


@njit(cache=True, nogil=True, error_model="numpy")  # IEEE division: x / 0 is ±inf or NaN, no check
def _meter_kernel(v, start, has_prev, seg_off, seg_len, a, sos, nsec, z, f, ix, ring, ring_pos,
                  seg, work):  # pragma: no cover - compiled
    """One pass over a chunk v [n_channels, n] (float32 or float64) inside one 30 s cycle;
    updates every state in place.

    sos: the KB chain's ``nsec`` biquads, then the optional high-pass's; z [section, 2, channel]
    their states; f [_NF, channel] the float states (rows _F_*), ix [3, channel] the KB_Fmax
    index and the peak indices (record, interval); ring [window, channel] the last second of v²,
    ring_pos (write position, samples filled); seg [2, segment, channel] the per-segment maxima
    of KB_F² and |v|; work [3, _TILE + 1, channel] scratch (the tile's velocity, its KB_F², its
    high-passed velocity; row 0 of the last the sample before the tile).

    Per tile of samples, every step sample by sample (so the result does not depend on how the
    record is cut into chunks) with the channels as the inner loop, which the compiler
    vectorises (the channels are independent): the recursions (biquads in transposed direct
    form II, as scipy.signal.sosfilt, and the KB_F² running mean); the maxima of |v| and KB_F²
    (the KB_Fmax sample looked up only when the maximum rises) and the 1 s window's running sum
    and maximum. Then, per channel, the tile's last zero crossing, and only for a channel with
    a new peak in the tile or a crossing pending after its peak, the peak bookkeeping one sample
    at a time. No fast-math: every operation rounds as written (the designed chain's shortcuts
    below are exact identities).
    """
    nch, n = v.shape
    nall = sos.shape[0]
    win = ring.shape[0]
    one_minus_a = 1.0 - a
    xin = work[0]   # rows 1..m: the tile's velocity [m/s]
    kbw = work[1]   # rows 1..m: KB_F²
    xh = work[2] if nall > nsec else xin  # rows 0..m: the velocity for peaks, crossings, window
    kbf2 = f[_F_KBF2]
    kbm_ = f[_F_KBMAX2]
    cy_ = f[_F_CYC2]
    ikb_ = f[_F_IKBMAX2]
    rs_ = f[_F_RING_SUM]
    ac_ = f[_F_RING_ACC]  # sum of v² since the last wrap, in write order
    prev_ = f[_F_PREV]
    kbi_ = ix[0]
    bm = np.empty(nch)    # KB_F² maximum of the block
    tm = np.empty(nch)    # |v| maximum of the tile (the velocity of the peaks)
    rsm = np.empty(nch)   # largest running sum over the complete windows of the tile
    # The chain as designed (din45669_1.weighting_sos): a 2-pole high-pass, b = g·[1, −2, 1], a
    # 2-pole low-pass, b = g·[1, 2, 1], and a 1-pole high-pass, b = g·[1, −1, 0], a2 = 0. Then
    # p = b0·y gives b1·y = ∓(p + p) and b2·y = p exactly (a product with 2 is exact, rounding is
    # symmetric), and the 1-pole's second state is ±0 (adding it changes no value but the sign
    # of a zero, which no square sees): one loop with 12 products a sample instead of 19.
    std = (nsec == 3 and sos[0, 1] == -2.0 * sos[0, 0] and sos[0, 2] == sos[0, 0]
           and sos[1, 1] == 2.0 * sos[1, 0] and sos[1, 2] == sos[1, 0]
           and sos[2, 1] == -sos[2, 0] and sos[2, 2] == 0.0 and sos[2, 5] == 0.0)
    s3, z3 = (sos, z) if std else (np.zeros((3, 6)), np.zeros((3, 2, nch)))
    b00, a01, a02 = s3[0, 0], s3[0, 4], s3[0, 5]
    b10, a11, a12 = s3[1, 0], s3[1, 4], s3[1, 5]
    b20, a21 = s3[2, 0], s3[2, 4]
    z00, z01, z10, z11, z20 = z3[0, 0], z3[0, 1], z3[1, 0], z3[1, 1], z3[2, 0]
    rp = ring_pos[0]      # all channels share one sample clock: one write position
    rf = ring_pos[1]
    for t0 in range(0, n, _TILE):  # tiles of samples: the scratch stays in the L1 cache
        t1 = min(t0 + _TILE, n)
        m = t1 - t0
        c = 0
        while c + 4 <= nch:  # the tile, channels inner, four rows at a time
            r0, r1, r2, r3 = v[c], v[c + 1], v[c + 2], v[c + 3]
            for j in range(m):
                xr = xin[j + 1]
                xr[c] = r0[t0 + j]
                xr[c + 1] = r1[t0 + j]
                xr[c + 2] = r2[t0 + j]
                xr[c + 3] = r3[t0 + j]
            c += 4
        for c in range(c, nch):
            row = v[c]
            for j in range(m):
                xin[j + 1, c] = row[t0 + j]
        # --- DIN 45669-1 chain on mm/s and KB_F² (DIN 4150-2); the optional high-pass
        if std:  # the chain as designed: its three sections in one loop
            for j in range(1, m + 1):
                vi = xin[j]
                yi = kbw[j]
                for c in range(nch):
                    p = b00 * (vi[c] * 1e3)
                    out = p + z00[c]
                    z00[c] = z01[c] - ((p + p) + a01 * out)   # (b1·y − a1·out) + z1
                    z01[c] = p - a02 * out                     # b2·y − a2·out
                    p = b10 * out
                    out = p + z10[c]
                    z10[c] = ((p + p) - a11 * out) + z11[c]
                    z11[c] = p - a12 * out
                    p = b20 * out
                    out = p + z20[c]
                    z20[c] = -(p + a21 * out)
                    s2 = a * kbf2[c] + one_minus_a * out * out
                    kbf2[c] = s2
                    yi[c] = s2
        else:
            for j in range(1, m + 1):
                vi = xin[j]
                yi = kbw[j]
                for c in range(nch):
                    yi[c] = vi[c] * 1e3
            _sections(kbw, m, sos, 0, nsec, z)
            for j in range(1, m + 1):
                yi = kbw[j]
                for c in range(nch):
                    yc = yi[c]
                    s2 = a * kbf2[c] + one_minus_a * yc * yc
                    kbf2[c] = s2
                    yi[c] = s2
        if nall > nsec:
            for j in range(1, m + 1):
                vi = xin[j]
                hi = xh[j]
                for c in range(nch):
                    hi[c] = vi[c]
            _sections(xh, m, sos, nsec, nall, z)
        # row 0: the sample before the tile; without one (record start, gap) the first sample
        # itself, so that no crossing is found before it
        hp = has_prev | (t0 > 0)
        x0 = xh[0]
        x1 = xh[1]
        for c in range(nch):
            x0[c] = prev_[c] if hp else x1[c]
        # --- maxima and the 1 s window, in blocks of samples without events (segment end, ring
        # wrap, first complete window) but at their last sample. A maximum is taken as
        # (x if x > m else m) + 0.0: the same value (no operand is ever -0.0), but a select the
        # compiler keeps as one (a bare select it turns into a conditional, masked, store)
        for c in range(nch):
            tm[c] = 0.0
        have = False
        i = t0
        while i < t1:
            sg = (seg_off + i) // seg_len
            left = seg_len - (seg_off + i) % seg_len   # samples left in segment sg
            mb = min(t1 - i, left, win - rp)
            if rf < win:
                mb = min(mb, win - rf)
            full = rf == win
            # a window ending on the wrap counts with the re-summed value (below)
            nupd = mb - 1 if rp + mb == win else mb
            sa_ = seg[1, sg]
            for c in range(nch):
                bm[c] = 0.0
            for k in range(mb):
                j = i + k - t0 + 1
                xr = xin[j]
                sr = kbw[j]
                for c in range(nch):  # PPV and the block's KB_F² maximum
                    ax = abs(xr[c])
                    s = sa_[c]
                    sa_[c] = (ax if ax > s else s) + 0.0
                    s2 = sr[c]
                    s = bm[c]
                    bm[c] = (s2 if s2 > s else s) + 0.0
                hr = xh[j]
                if nall > nsec:
                    for c in range(nch):  # the tile's maximum of the high-passed |v|
                        ax = abs(hr[c])
                        s = tm[c]
                        tm[c] = (ax if ax > s else s) + 0.0
                rr = ring[rp + k]
                if full & (k < nupd) & have:  # a complete window ends here
                    for c in range(nch):  # the 1 s window: running sum of v², its maximum
                        x = hr[c]
                        x2 = x * x
                        r = rs_[c] + (x2 - rr[c])
                        rr[c] = x2
                        rs_[c] = r
                        ac_[c] += x2
                        q = rsm[c]
                        rsm[c] = (r if r > q else q) + 0.0
                else:
                    for c in range(nch):
                        x = hr[c]
                        x2 = x * x
                        r = rs_[c] + (x2 - rr[c])
                        rr[c] = x2
                        rs_[c] = r
                        ac_[c] += x2
                    if full & (k < nupd):  # the tile's first complete window ends here
                        for c in range(nch):
                            rsm[c] = rs_[c]
                        have = True
            sk_ = seg[0, sg]
            for c in range(nch):
                b = bm[c]
                s = sk_[c]
                sk_[c] = (b if b > s else s) + 0.0
                s = cy_[c]
                cy_[c] = (b if b > s else s) + 0.0
                s = ikb_[c]
                ikb_[c] = (b if b > s else s) + 0.0
                if nall == nsec:  # no sample of the segment before the tile is above the peak
                    s = sa_[c]
                    tm[c] = (s if s > tm[c] else tm[c]) + 0.0
            for c in range(nch):
                if bm[c] > kbm_[c]:  # a new KB_Fmax: its first sample
                    b = bm[c]
                    for k in range(mb):
                        if kbw[i + k - t0 + 1, c] == b:
                            kbm_[c] = b
                            kbi_[c] = start + i + k
                            break
            # --- the events at the block's last sample
            rp += mb
            if rp == win:
                rp = 0
                for c in range(nch):  # re-sum once per window: no drift of the running sum
                    rs_[c] = ac_[c]   # (the sum of the window in the order it was written)
                    ac_[c] = 0.0
                if full:  # this sample's window counts with the re-summed value
                    for c in range(nch):
                        r = rs_[c]
                        rsm[c] = r if (not have) | (r > rsm[c]) else rsm[c]
                    have = True
            if rf < win:
                rf += mb
                if rf == win:  # the first complete window ends here
                    for c in range(nch):
                        r = rs_[c]
                        rsm[c] = r if (not have) | (r > rsm[c]) else rsm[c]
                    have = True
            i += mb
        if have:
            vms = f[_F_VMS2]
            for c in range(nch):
                # max(rs) / win is max(rs / win) exactly (a correctly rounded division by a
                # positive number keeps the order)
                ms = rsm[c] / win
                vm = vms[c]
                vms[c] = ms if (vm != vm) | (ms > vm) else vm
        # --- peaks and the crossings around them
        for c in range(nch):
            pk1 = f[_F_PEAK1, c]
            i0 = ix[1, c]
            i1 = ix[2, c]
            af0 = f[_F_AFTER, c]
            af1 = f[_F_AFTER1, c]
            if ((i0 >= 0) & (af0 != af0)) | ((i1 >= 0) & (af1 != af1)) | (tm[c] > pk1):
                # a new peak in the tile, or a crossing pending after a peak: sample by sample
                pk0 = f[_F_PEAK, c]
                bf0 = f[_F_BEFORE, c]
                bf1 = f[_F_BEFORE1, c]
                lc = f[_F_LAST_CROSS, c]
                prev = xh[0, c]
                for j in range(1, m + 1):
                    g = start + t0 + j - 1
                    x = xh[j, c]
                    if (prev >= 0.0) != (x >= 0.0):
                        tc = g - 1 + prev / (prev - x)
                        lc = tc
                        if (i0 >= 0) & (af0 != af0):  # pending (NaN)
                            af0 = tc
                        if (i1 >= 0) & (af1 != af1):
                            af1 = tc
                    ax = abs(x)
                    if ax > pk1:  # the interval peak is never above the record peak
                        pk1 = ax
                        i1 = g
                        bf1 = lc
                        af1 = _NAN
                        if ax > pk0:
                            pk0 = ax
                            i0 = g
                            bf0 = lc
                            af0 = _NAN
                    prev = x
                f[_F_LAST_CROSS, c] = lc
                f[_F_PEAK, c] = pk0
                f[_F_PEAK1, c] = pk1
                ix[1, c] = i0
                ix[2, c] = i1
                f[_F_BEFORE, c] = bf0
                f[_F_BEFORE1, c] = bf1
                f[_F_AFTER, c] = af0
                f[_F_AFTER1, c] = af1
            else:  # only the tile's last crossing
                x = xh[m, c]
                for j in range(m, 0, -1):
                    pv = xh[j - 1, c]
                    if (pv >= 0.0) != (x >= 0.0):
                        f[_F_LAST_CROSS, c] = start + t0 + j - 2 + pv / (pv - x)
                        break
                    x = pv
            prev_[c] = xh[m, c]
    ring_pos[0] = rp
    ring_pos[1] = rf


@njit(cache=True, nogil=True, error_model="numpy")
def _sections(x, m, sos, k0, k1, z):  # pragma: no cover - compiled
    """Biquads k0..k1-1 of ``sos`` (transposed direct form II, as scipy.signal.sosfilt) in place
    on rows 1..m of x [row, channel], section by section, with their states z."""
    nch = x.shape[1]
    for k in range(k0, k1):
        b0, b1, b2, a1, a2 = sos[k, 0], sos[k, 1], sos[k, 2], sos[k, 4], sos[k, 5]
        z0 = z[k, 0]
        z1 = z[k, 1]
        for j in range(1, m + 1):
            xj = x[j]
            for c in range(nch):
                y = xj[c]
                out = b0 * y + z0[c]
                z0[c] = b1 * y - a1 * out + z1[c]
                z1[c] = b2 * y - a2 * out
                xj[c] = out


#: chunks up to this many values are checked for NaN/Inf by :func:`_all_finite` (no temporary
#: array: a few µs less per chunk), larger ones by numpy (faster per value on strided rows)
_SMALL = 4096


@njit(cache=True, nogil=True)
def _all_finite(v):  # pragma: no cover - compiled
    """True when every sample of v [n_channels, n] is finite (no NaN, no ±inf)."""
    n = 0
    for c in range(v.shape[0]):
        row = v[c]
        for i in range(row.shape[0]):
            n += abs(row[i]) <= 1.7976931348623157e308  # False for NaN and ±inf
    return n == v.shape[0] * v.shape[1]


def kb_f_series(v_m_s, fs_hz: float) -> np.ndarray:
    """KB_F(t) of every sample [-] (scipy filters; for plots and as a cross-check of the meter)."""
    v = np.atleast_2d(np.asarray(v_m_s, dtype=np.float64))
    kb = signal.sosfilt(din45669_1.weighting_sos(fs_hz), v * 1e3, axis=-1)
    a = math.exp(-1.0 / (fs_hz * din4150_2.TAU_S))
    return np.sqrt(signal.lfilter([1.0 - a], [1.0, -a], kb * kb, axis=-1))
