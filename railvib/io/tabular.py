"""Reading records from CSV, WAV and NPZ files, validated: every error names file, line, channel.

CSV: a header row; the first column ``time`` in s; every other column one channel of velocity
(m/s, or mm/s with unit="mm/s"). WAV: integer or float PCM, one channel per WAV channel, scaled
by ``scale`` (m/s per full scale; 8-bit PCM is unsigned, centred on 128). NPZ: an array ``time``
[s] and one array per channel. miniSEED and SAC (read by ObsPy, imported only for them): one
trace per channel, named by its SEED id ``NET.STA.LOC.CHA``, with the file's own start times and
rates (:func:`read_seismic`; gaps and overlaps are reported, overlapping samples after the first
data are dropped).

:func:`read_columns` gives the raw, validated columns of any of the three (the file backend of
the sensor driver replays them, irregular or gapped records too); :func:`read_record` a
regularly sampled velocity record (the analyzer). On any bytes the only exception raised is
:class:`RecordError`.
"""
from __future__ import annotations

import csv
import pathlib
import re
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
    problems: list = None   # what the reader found and resolved (e.g. overlaps), one line each


def _csv_columns(path: pathlib.Path) -> tuple[np.ndarray, list, np.ndarray]:
    """(time [s], channel names, values [n_channels, n]) of a CSV file, every cell a finite number."""
    try:
        with path.open(newline="", encoding="utf-8-sig") as fh:  # -sig: a spreadsheet's byte-order mark
            rows = list(csv.reader(fh))
    except (OSError, UnicodeDecodeError, csv.Error) as exc:
        raise RecordError(f"{path}: cannot read as CSV: {exc}") from None
    if not rows:
        raise RecordError(f"{path}: empty file; expected a header row 'time,<channel>,...'")
    header = [h.strip() for h in rows[0]]
    if len(header) < 2 or header[0].lower() not in ("time", "time_s", "t"):
        first = ",".join(rows[0])
        why = ("; the file looks separated by ';' (a German-locale spreadsheet's CSV): save it with ',' and a '.' "
               "decimal point" if len(header) < 2 and ";" in first else
               "; separated by tabs: save it with ','" if len(header) < 2 and "\t" in first else
               f"; the first column must be named time, time_s or t (in s), not {header[0][:40]!r}"
               if len(header) >= 2 else "")
        raise RecordError(f"{path}: line 1: expected a header 'time,<channel>,...', got {str(rows[0])[:200]}{why}")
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
                raise RecordError(f"{path}: line {line}, {col}: {cell[:40]!r} is not a number") from None
    bad = ~np.isfinite(data)
    if bad.any():
        i, j = np.argwhere(bad)[0]
        col = "time" if j == 0 else f"channel {header[j]!r}"
        hint = ("" if j == 0 else "; for a gap in the record leave its rows out and analyze the file through a "
                "sensors file with a file backend, which takes the jump in time as a gap")
        raise RecordError(f"{path}: line {i + 2}, {col}: {rows[i + 1][j].strip()[:40]!r} is not a finite number{hint}")
    return data[:, 0], names, data[:, 1:].T


def read_csv(path, unit: str = "m/s") -> Record:
    path = pathlib.Path(path)
    if unit not in UNITS_TO_M_S:
        raise RecordError(f"{path}: unit {unit!r}: expected one of {', '.join(UNITS_TO_M_S)}")
    t, names, values = _csv_columns(path)
    fs = regular_sample_rate(path, t)
    return Record(names, values * UNITS_TO_M_S[unit], fs, float(t[0]), str(path))


def regular_sample_rate(path, t) -> float:
    """Sample rate [Hz] of a time column [s]; RecordError naming the line if it is not regular."""
    if t.size < 2:
        raise RecordError(f"{path}: {t.size} data rows; expected at least 2")
    dt = np.diff(t)
    nonmono = np.flatnonzero(dt <= 0)
    if nonmono.size:
        k = nonmono[0]
        raise RecordError(f"{path}: line {k + 3}: time {float(t[k + 1])!r} s does not increase "
                          f"(previous {float(t[k])!r} s)")
    # the mean step over the whole record is the best estimate of the sample interval
    step = float((t[-1] - t[0]) / (t.size - 1))
    if not (np.isfinite(step) and step > 0 and np.isfinite(1.0 / step)):
        raise RecordError(f"{path}: time runs {float(t[0])!r}..{float(t[-1])!r} s; expected a finite sample "
                          "interval > 0")
    off = np.abs(t - (t[0] + step * np.arange(t.size))) / step
    irregular = np.flatnonzero(off > REGULARITY_TOLERANCE)
    if irregular.size:
        # a jump (a gap, a clock reset) moves the mean step: name the first row whose step is far from
        # the median step, the line of the jump, rather than the first row off the mean grid
        med = float(np.median(dt))
        jumps = np.flatnonzero(np.abs(dt - med) > REGULARITY_TOLERANCE * med)
        if jumps.size and med > 0:
            j = jumps[0]
            raise RecordError(f"{path}: line {j + 3}: time {float(t[j + 1])!r} s comes {float(dt[j]):.6g} s after the "
                              f"previous row, off the regular grid of {med:.6g} s steps ({jumps.size} such step"
                              f"{'s' if jumps.size > 1 else ''}); "
                              "expected a regularly sampled record (for a gap, analyze the file through a sensors "
                              "file with a file backend, which takes the jump as a gap)")
        k = irregular[0]
        raise RecordError(f"{path}: line {k + 2}: time {float(t[k])!r} s is {off[k]:.2f} sample intervals off the "
                          f"regular grid of {step:.6g} s ({irregular.size} such rows; steps range "
                          f"{dt.min():.6g}..{dt.max():.6g} s); expected a regularly sampled record")
    return 1.0 / step


def _wav_columns(path: pathlib.Path, problems: list | None = None) -> tuple[float, np.ndarray]:
    """(sample rate [Hz], values [n_channels, n] in full-scale units, ±1) of a WAV file. A file that
    ends before the length its header announces (cut, or still being written) is read as far as it
    goes, and ``problems`` gets a line saying how much of it is there."""
    import warnings
    from scipy.io import wavfile
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")  # WavFileWarning on unknown chunks: the data are still read
            fs, data = wavfile.read(path, mmap=False)
    except Exception as exc:  # scipy raises ValueError, struct.error, EOFError, ... on a damaged file
        raise RecordError(f"{path}: not a readable WAV file ({type(exc).__name__}: {str(exc)[:120]})") from None
    for w in caught:
        m = re.search(r"finished at (\d+) bytes, expected (\d+) bytes", str(w.message))
        if m and problems is not None:
            got, want = int(m.group(1)), int(m.group(2))
            frames = data.shape[0]
            # what is missing is samples: the header was read whole
            stated = frames + (want - got) / (data.dtype.itemsize * (data.shape[1] if data.ndim > 1 else 1))
            problems.append(f"{path}: the WAV file ends early: its header announces {want} bytes, the file holds "
                            f"{got} ({frames / fs:.3g} s of {stated / fs:.3g} s): cut, or still being written; "
                            "analyzed as far as it goes")
    data = np.atleast_2d(data.T) if data.ndim > 1 else data[None, :]
    if not (np.isfinite(fs) and fs > 0) or data.shape[1] == 0:
        raise RecordError(f"{path}: WAV file with sample rate {fs} Hz and {data.shape[1]} frames; "
                          "expected a rate > 0 and at least one frame")
    if data.dtype == np.uint8:  # 8-bit PCM is unsigned: 128 is zero
        v = (data.astype(np.float64) - 128.0) / 128.0
    elif np.issubdtype(data.dtype, np.integer):
        v = data.astype(np.float64) / (float(np.iinfo(data.dtype).max) + 1.0)
    else:
        v = data.astype(np.float64)
        if not np.isfinite(v).all():
            raise RecordError(f"{path}: WAV float samples that are not finite")
    return float(fs), v


def read_wav(path, scale_m_s: float) -> Record:
    path = pathlib.Path(path)
    if not (scale_m_s > 0):
        raise RecordError(f"{path}: --scale {scale_m_s}: expected m/s per full scale > 0")
    problems: list = []
    fs, v = _wav_columns(path, problems)
    names = [f"ch{i}" for i in range(v.shape[0])]
    return Record(names, v * scale_m_s, fs, 0.0, str(path), problems)


def _npz_columns(path: pathlib.Path) -> tuple[np.ndarray, list, np.ndarray]:
    try:
        with open(path, "rb") as fh:   # our own handle: numpy leaves its own open when a damaged archive raises
            d = np.load(fh, allow_pickle=False)
            if not hasattr(d, "files"):
                raise ValueError("a single array, not an archive of arrays")
            with d:
                arrays = {k: np.asarray(d[k], dtype=np.float64) for k in d.files}
    except Exception as exc:  # zipfile, pickle refusal, dtype, ...: the file is not what we need
        raise RecordError(f"{path}: not a readable NPZ file ({type(exc).__name__}: {str(exc)[:120]})") from None
    if "time" not in arrays:
        raise RecordError(f"{path}: no array 'time' (seconds) in {sorted(arrays)}")
    t = arrays.pop("time")
    if t.ndim != 1:
        raise RecordError(f"{path}: array 'time' has shape {t.shape}; expected one dimension")
    if not arrays:
        raise RecordError(f"{path}: no channel array beside 'time'")
    for k, a in arrays.items():
        if a.shape != t.shape:
            raise RecordError(f"{path}: array {k!r} has shape {a.shape}, 'time' has {t.shape}")
        if not np.isfinite(a).all():
            raise RecordError(f"{path}: array {k!r}: sample {int(np.argmin(np.isfinite(a)))} is not finite")
    if not np.isfinite(t).all():
        raise RecordError(f"{path}: array 'time': sample {int(np.argmin(np.isfinite(t)))} is not finite")
    names = list(arrays)
    return t, names, np.array([arrays[k] for k in names])


def read_columns(path, problems: list | None = None) -> tuple[np.ndarray, list, np.ndarray]:
    """(time [s], channel names, values [n_channels, n]) of a CSV, WAV or NPZ file, as recorded:
    CSV and NPZ values as written, WAV values in full-scale units (±1, names ch0, ch1, ...).
    Times are finite but not checked for regularity (see :func:`regular_sample_rate`). ``problems``:
    a list that gets one line per thing read but not as the file says (a WAV cut short)."""
    path = pathlib.Path(path)
    if not path.is_file():
        raise RecordError(f"{path}: no such file")
    suffix = path.suffix.lower()
    if suffix == ".csv":
        return _csv_columns(path)
    if suffix == ".wav":
        fs, v = _wav_columns(path, problems)
        return np.arange(v.shape[1]) / fs, [f"ch{i}" for i in range(v.shape[0])], v
    if suffix == ".npz":
        return _npz_columns(path)
    raise RecordError(f"{path}: unknown file type {suffix!r}; expected .csv, .wav or .npz")


def read_record(path, unit: str = "m/s", scale_m_s: float | None = None) -> Record:
    """Read a CSV, WAV, miniSEED or SAC record by its suffix."""
    path = pathlib.Path(path)
    if not path.exists():
        raise RecordError(f"{path}: no such file")
    suffix = path.suffix.lower()
    if suffix == ".csv":
        return read_csv(path, unit)
    if suffix in SEISMIC_SUFFIXES:
        return read_seismic_record(path, unit)
    if suffix == ".wav":
        if scale_m_s is None:
            raise RecordError(f"{path}: a WAV file needs --scale (m/s per full scale)")
        return read_wav(path, scale_m_s)
    raise RecordError(f"{path}: unknown record type {suffix!r}; expected .csv, .wav, "
                      f"{', '.join(SEISMIC_SUFFIXES)} or a bag directory")


#: file endings read as seismic recorder files (ObsPy: miniSEED, SAC)
SEISMIC_SUFFIXES = (".mseed", ".miniseed", ".sac")


@dataclass
class Segment:
    """Contiguous samples of one channel as recorded: ``values`` from ``t0_s`` [epoch s] at ``fs_hz``."""
    channel: str
    t0_s: float
    fs_hz: float
    values: np.ndarray


def _utc(t_s: float) -> str:
    import datetime
    return datetime.datetime.fromtimestamp(t_s, datetime.timezone.utc).strftime("%Y-%m-%dT%H:%M:%S.%f")[:-3] + "Z"


def read_seismic(path) -> tuple[dict, list]:
    """({SEED id: [Segment, ...] in time order}, problems) of a miniSEED or SAC file (ObsPy).

    Values are as recorded (counts, or the unit the recorder wrote). Segments of one channel that
    continue each other (within half a sample) are joined; a gap stays a gap between two segments
    (one problem line each: where, how long, how many samples); where segments overlap, the first
    data are kept and the later samples of the overlap dropped (one problem line each, with the
    number dropped). A sample rate that changes within a channel is an error.
    """
    path = pathlib.Path(path)
    if not path.is_file():
        raise RecordError(f"{path}: no such file")
    fmt = "SAC" if path.suffix.lower() == ".sac" else "MSEED"
    import warnings
    try:
        from obspy import read
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            stream = read(str(path), format=fmt)
    except Exception as exc:  # ObsPy raises many kinds on a damaged or foreign file
        raise RecordError(f"{path}: not a readable {'SAC' if fmt == 'SAC' else 'miniSEED'} file "
                          f"({type(exc).__name__}: {str(exc)[:120]})") from None
    by_id: dict = {}
    for tr in stream:
        fs = float(tr.stats.sampling_rate)
        if not (np.isfinite(fs) and fs > 0):
            raise RecordError(f"{path}: trace {tr.id}: sample rate {fs!r} Hz; expected a finite rate > 0")
        v = np.asarray(tr.data, dtype=np.float64)
        if v.size == 0:
            continue
        if not np.isfinite(v).all():
            raise RecordError(f"{path}: trace {tr.id}: sample {int(np.argmin(np.isfinite(v)))} is not finite")
        by_id.setdefault(tr.id, []).append(Segment(tr.id, float(tr.stats.starttime.timestamp), fs, v))
    if not by_id:
        raise RecordError(f"{path}: no samples in any trace")
    problems, out = [f"{path}: {str(w.message)[:200]}" for w in caught[:4]], {}   # e.g. a failed Steim check
    for cid, segs in by_id.items():
        segs.sort(key=lambda s: s.t0_s)
        merged = [segs[0]]
        for s in segs[1:]:
            last = merged[-1]
            if abs(s.fs_hz - last.fs_hz) > 1e-6 * last.fs_hz:
                raise RecordError(f"{path}: trace {cid}: sample rate changes from {last.fs_hz:g} Hz to "
                                  f"{s.fs_hz:g} Hz at {_utc(s.t0_s)}; expected one rate per channel")
            end = last.t0_s + last.values.size / last.fs_hz
            lag = (s.t0_s - end) * last.fs_hz      # in samples: > 0 gap, < 0 overlap
            if lag < -0.5:
                cut = int(round(-lag))
                problems.append(f"{path}: {cid}: overlap of {cut / last.fs_hz:.6g} s at {_utc(s.t0_s)}: the first "
                                f"data kept, {min(cut, s.values.size)} later samples dropped")
                if cut >= s.values.size:
                    continue
                s = Segment(cid, s.t0_s + cut / s.fs_hz, s.fs_hz, s.values[cut:])
                lag = (s.t0_s - end) * last.fs_hz
            if lag > 0.5:
                problems.append(f"{path}: {cid}: gap of {lag / last.fs_hz:.6g} s ({int(round(lag))} samples) "
                                f"at {_utc(end)}")
                merged.append(s)
            else:
                merged[-1] = Segment(cid, last.t0_s, last.fs_hz, np.concatenate([last.values, s.values]))
        out[cid] = merged
    return out, problems


def read_seismic_record(path, unit: str = "m/s") -> Record:
    """A regularly sampled velocity record (the analyzer) of a miniSEED or SAC file: every trace a
    channel named by its SEED id, values in ``unit`` (the file carries none; the caller states it).
    Traces must share one rate and have no gap; they are cut to their common time span (what is
    cut and every overlap resolved is in ``problems``)."""
    path = pathlib.Path(path)
    if unit not in UNITS_TO_M_S:
        raise RecordError(f"{path}: unit {unit!r}: expected one of {', '.join(UNITS_TO_M_S)}")
    segs, problems = read_seismic(path)
    gapped = [cid for cid, s in segs.items() if len(s) > 1]
    if gapped:
        first_gap = next(p for p in problems if ": gap of " in p)
        raise RecordError(f"{first_gap}; analyze needs gap-free traces: give it a sensors file "
                          f"with a file backend on {path.name} (each gap becomes a flagged chunk)")
    names = sorted(segs)
    rates = {cid: segs[cid][0].fs_hz for cid in names}
    fs = rates[names[0]]
    odd = [cid for cid in names if abs(rates[cid] - fs) > 1e-6 * fs]
    if odd:
        raise RecordError(f"{path}: trace {odd[0]} at {rates[odd[0]]:g} Hz, {names[0]} at {fs:g} Hz; analyze needs "
                          "one rate: give it a sensors file with a file backend (each channel at its own rate)")
    t0 = max(segs[c][0].t0_s for c in names)
    t1 = min(segs[c][0].t0_s + segs[c][0].values.size / fs for c in names)
    n = int(np.floor((t1 - t0) * fs + 0.5))
    if n < 2:
        raise RecordError(f"{path}: the traces {', '.join(names)} share {max(n, 0)} samples; expected at least 2")
    cols = []
    for c in names:
        s = segs[c][0]
        k = int(round((t0 - s.t0_s) * fs))
        if k or s.values.size - k != n:
            problems.append(f"{path}: {c}: cut to the common time span of the traces: {k} samples before "
                            f"{_utc(t0)} and {s.values.size - k - n} after {_utc(t0 + n / fs)} not analyzed")
        cols.append(s.values[k:k + n])
    problems.append(f"{path}: values taken as {unit} (miniSEED and SAC carry no unit; --unit, or a sensors file "
                    "with the calibration or a StationXML response)")
    return Record(names, np.array(cols) * UNITS_TO_M_S[unit], fs, t0, str(path), problems)
