"""Reading velocity records from CSV and WAV files, validated: every error names file, line, channel.

CSV: a header row; the first column ``time`` in s; every other column one channel of velocity
(m/s, or mm/s with unit="mm/s"). WAV: integer or float PCM, one channel per WAV channel, scaled
by ``scale`` (m/s per full scale).
"""
from __future__ import annotations

import csv
import pathlib
from dataclasses import dataclass

import numpy as np

UNITS_TO_M_S = {"m/s": 1.0, "mm/s": 1e-3}
#: a time stamp may deviate this much (in sample intervals) from the regular grid fitted to the
#: record: covers time columns printed with few digits, catches jitter and missing samples
REGULARITY_TOLERANCE = 0.05


class RecordError(ValueError):
    """A record file that cannot be evaluated as it is."""


@dataclass
class Record:
    """A regularly sampled multichannel velocity record [m/s]."""
    channels: list
    v_m_s: np.ndarray       # [n_channels, n_samples]
    fs_hz: float
    t0_s: float
    source: str


def read_csv(path, unit: str = "m/s") -> Record:
    path = pathlib.Path(path)
    if unit not in UNITS_TO_M_S:
        raise RecordError(f"{path}: unit {unit!r}: expected one of {', '.join(UNITS_TO_M_S)}")
    try:
        with path.open(newline="") as fh:
            rows = list(csv.reader(fh))
    except (OSError, UnicodeDecodeError) as exc:
        raise RecordError(f"{path}: cannot read: {exc}") from None
    if not rows:
        raise RecordError(f"{path}: empty file; expected a header row 'time,<channel>,...'")
    header = [h.strip() for h in rows[0]]
    if len(header) < 2 or header[0].lower() not in ("time", "time_s", "t"):
        raise RecordError(f"{path}: line 1: expected a header 'time,<channel>,...', got {rows[0]!r}")
    names = header[1:]
    for j, name in enumerate(names):
        if not name:
            raise RecordError(f"{path}: line 1: column {j + 2} has no channel name")
    if len(set(names)) != len(names):
        raise RecordError(f"{path}: line 1: duplicate channel names in {names}")
    data = np.empty((len(rows) - 1, len(header)))
    for i, row in enumerate(rows[1:]):
        line = i + 2
        if len(row) != len(header):
            raise RecordError(f"{path}: line {line}: {len(row)} fields, expected {len(header)}")
        for j, cell in enumerate(row):
            try:
                data[i, j] = float(cell)
            except ValueError:
                col = "time" if j == 0 else f"channel {header[j]!r}"
                raise RecordError(f"{path}: line {line}, {col}: {cell!r} is not a number") from None
    bad = ~np.isfinite(data)
    if bad.any():
        i, j = np.argwhere(bad)[0]
        col = "time" if j == 0 else f"channel {header[j]!r}"
        raise RecordError(f"{path}: line {i + 2}, {col}: {rows[i + 1][j].strip()!r} is not a finite number")
    t = data[:, 0]
    fs = regular_sample_rate(path, t)
    return Record(names, data[:, 1:].T * UNITS_TO_M_S[unit], fs, float(t[0]), str(path))


def regular_sample_rate(path, t) -> float:
    """Sample rate [Hz] of a time column [s]; RecordError naming the line if it is not regular."""
    if t.size < 2:
        raise RecordError(f"{path}: {t.size} data rows; expected at least 2")
    dt = np.diff(t)
    nonmono = np.flatnonzero(dt <= 0)
    if nonmono.size:
        k = nonmono[0]
        raise RecordError(f"{path}: line {k + 3}: time {t[k + 1]!r} s does not increase "
                          f"(previous {t[k]!r} s)")
    # the mean step over the whole record is the best estimate of the sample interval
    step = float((t[-1] - t[0]) / (t.size - 1))
    off = np.abs(t - (t[0] + step * np.arange(t.size))) / step
    irregular = np.flatnonzero(off > REGULARITY_TOLERANCE)
    if irregular.size:
        k = irregular[0]
        raise RecordError(f"{path}: line {k + 2}: time {t[k]!r} s is {off[k]:.2f} sample intervals off the "
                          f"regular grid of {step:.6g} s ({irregular.size} such rows; steps range "
                          f"{dt.min():.6g}..{dt.max():.6g} s); expected a regularly sampled record")
    return 1.0 / step


def read_wav(path, scale_m_s: float) -> Record:
    from scipy.io import wavfile
    path = pathlib.Path(path)
    if not (scale_m_s > 0):
        raise RecordError(f"{path}: --scale {scale_m_s}: expected m/s per full scale > 0")
    try:
        fs, data = wavfile.read(path)
    except (OSError, ValueError) as exc:
        raise RecordError(f"{path}: not a readable WAV file: {exc}") from None
    data = np.atleast_2d(data.T) if data.ndim > 1 else data[None, :]
    if np.issubdtype(data.dtype, np.integer):
        full = float(np.iinfo(data.dtype).max) + 1.0
        if data.dtype == np.uint8:
            data = data.astype(np.float64) - 128.0
            full = 128.0
        v = data.astype(np.float64) / full * scale_m_s
    else:
        v = data.astype(np.float64) * scale_m_s
    names = [f"ch{i}" for i in range(v.shape[0])]
    return Record(names, v, float(fs), 0.0, str(path))


def read_record(path, unit: str = "m/s", scale_m_s: float | None = None) -> Record:
    """Read a CSV or WAV record by its suffix."""
    path = pathlib.Path(path)
    if not path.exists():
        raise RecordError(f"{path}: no such file")
    suffix = path.suffix.lower()
    if suffix == ".csv":
        return read_csv(path, unit)
    if suffix == ".wav":
        if scale_m_s is None:
            raise RecordError(f"{path}: a WAV file needs --scale (m/s per full scale)")
        return read_wav(path, scale_m_s)
    raise RecordError(f"{path}: unknown record type {suffix!r}; expected .csv, .wav or a bag directory")
