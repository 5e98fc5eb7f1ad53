"""DIN 4150-3 alarms of the comparator on a catalogue of signal shapes, against the table itself.

Each shape (windowed sines, two-tone sums, damped oscillations, an oscillator hit by a half-sine
force, half-sine pulses, triangle and saw waves, band-limited saws, band noise) is placed at every
``--step``-th sample phase of a 50 ms chunk (2048 Hz, 102 samples) after 1.2 s of quiet, with
10 µm/s of noise, and scaled so that max |v| / limit = 1 exactly, where the limit is the line 2
foundation value at the zero-crossing frequency of each half cycle of the clean signal (the
whole record known: the yardstick). Fed chunk by chunk to a :class:`Comparator` at 0.95 and at
1.05 of that scale: an ALARM at 0.95 is a false alarm, none at 1.05 a missed one.

    ./run python bench/alarm_shapes.py [--step 3] [--workers 2]

Prints the counts per family and one JSON line ``{"runs", "false_alarms_0_95", "missed_1_05", ...}``.

Not an independent validation of the comparator's gates: their constants (railvib.signal.frequency)
were chosen while looking at this catalogue's counts. It shows where the estimate stands and catches
a regression; the closed-form tests (tests/test_peak_frequency.py, tests/test_comparator_core.py)
are the validation.
"""
import argparse
import json
import math
import os
import sys
from concurrent.futures import ProcessPoolExecutor

import numpy as np
from scipy import signal as sps

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

FS, N = 2048.0, 102
PRE, POST = 24 * N, 12 * N


def table_m_s(f_hz):
    """DIN 4150-3 Table 1, line 2, foundation: 5 mm/s to 10 Hz, 15 at 50, 20 at 100 (written here from
    the standard, not through railvib.standards, so that the yardstick is not the code under test)."""
    return 1e-3 * float(np.interp(f_hz if math.isfinite(f_hz) else 1.0, [1, 10, 50, 100], [5, 5, 15, 20]))


def reference_limit(clean):
    """Per sample the table value at the zero-crossing frequency of its half cycle [m/s] (inf
    outside complete half cycles)."""
    sg = np.sign(clean)
    change = np.flatnonzero(sg[1:] != sg[:-1]) + 1
    lim = np.full(clean.size, np.inf)
    for a, b in zip(np.r_[0, change], np.r_[change, clean.size]):
        if sg[a] == 0 or a == 0 or b == clean.size:
            continue
        t0 = a - 1 + clean[a - 1] / (clean[a - 1] - clean[a])
        t1 = b - 1 + clean[b - 1] / (clean[b - 1] - clean[b])
        lim[a:b] = table_m_s(FS / (2 * (t1 - t0)))
    return lim


def catalogue():
    def win(f, cyc, phi):
        sg = cyc / f
        t = np.arange(-4 * sg, 4 * sg, 1 / FS)
        return np.sin(2 * np.pi * f * t + phi) * np.exp(-0.5 * (t / sg) ** 2)

    def two(f1, f2, a2, ph, sg=0.2):
        t = np.arange(-4 * sg, 4 * sg, 1 / FS)
        return (np.sin(2 * np.pi * f1 * t) + a2 * np.sin(2 * np.pi * f2 * t + ph)) * np.exp(-0.5 * (t / sg) ** 2)

    def damped(f, z):
        w = 2 * np.pi * f
        t = np.arange(0, 6 / (z * w), 1 / FS)
        return np.exp(-z * w * t) * np.sin(w * math.sqrt(1 - z * z) * t)

    def forced(f, z, pulse_s):     # velocity of an f Hz oscillator under a half-sine force
        w = 2 * np.pi * f
        t = np.arange(0, 6 / (z * w) + pulse_s, 1 / FS)
        force = np.where(t < pulse_s, np.sin(np.pi * t / pulse_s), 0.0)
        return sps.lsim(sps.lti([1.0, 0.0], [1.0, 2 * z * w, w * w]), force, t)[1]

    def wave(f, kind):
        t = np.arange(0, 5 / f, 1 / FS)
        return {"triangle": lambda: sps.sawtooth(2 * np.pi * f * t + np.pi / 2, 0.5),
                "saw_up": lambda: sps.sawtooth(2 * np.pi * f * t, 1.0),
                "saw_down": lambda: sps.sawtooth(2 * np.pi * f * t, 0.0)}[kind]()

    def bl_saw(f, sign, cyc=3):
        sg = cyc / f
        t = np.arange(-4 * sg, 4 * sg, 1 / FS)
        x = sum((-1) ** (k + 1) * np.sin(2 * np.pi * k * f * t) / k for k in range(1, 5))
        return sign * x * np.exp(-0.5 * (t / sg) ** 2)

    def band_noise(lo, hi, seed, sg=0.25):
        t = np.arange(-4 * sg, 4 * sg, 1 / FS)
        sos = sps.butter(4, [lo, hi], btype="band", fs=FS, output="sos")
        w = sps.sosfilt(sos, np.random.default_rng(seed).standard_normal(t.size + 4096))[4096:]
        return w * np.exp(-0.5 * (t / sg) ** 2)

    cat = []
    for f in (4, 6, 8, 10, 12, 15, 20, 25, 30, 40, 50, 60):
        for cyc in (1.0, 2.0, 4.0):
            for phi in (0.0, np.pi / 2):
                cat.append(("windowed sine", win(f, cyc, phi)))
    for f1, f2 in ((8, 30), (8, 45), (8, 60), (15, 45), (20, 60), (12, 36)):
        for ph in (0.0, np.pi / 2, np.pi):
            cat.append(("two-tone", two(f1, f2, 0.3, ph)))
    for f in (10, 15, 25, 40):
        for z in (0.03, 0.1, 0.3):
            cat.append(("damped", damped(f, z)))
    for f, p in ((15, 0.01), (15, 0.03), (15, 0.06), (25, 0.02), (40, 0.01)):
        cat.append(("forced oscillator", forced(f, 0.05, p)))
    for f in (8, 12, 20, 30, 50):
        t = np.arange(0, 1 / (2 * f), 1 / FS)
        cat.append(("half-sine pulse", np.sin(2 * np.pi * f * t)))
    for f in (12, 20, 30, 45):
        for kind in ("triangle", "saw_up", "saw_down"):
            cat.append(("triangle/saw", wave(f, kind)))
        for sign in (1, -1):
            cat.append(("band-limited saw", bl_saw(f, sign)))
    for lo, hi in ((5, 60), (10, 40), (20, 60)):
        for seed in range(8):
            cat.append(("band noise", band_noise(lo, hi, seed)))
    return cat


def alarms(v) -> int:
    from railvib.monitoring.comparator import ChunkIn, Comparator
    from railvib.monitoring.episodes import ALARM
    c = Comparator()
    n = 0
    for k in range(v.size // N):
        out, _, _ = c.process(ChunkIn("g", 100.0 + k * N / FS, FS, ["z"], v[None, k * N:(k + 1) * N], k))
        n += sum(1 for a in out if a.standard == "DIN 4150-3" and a.severity == ALARM)
    return n


def run_shape(args):
    family, shape, step = args
    shape = shape / np.max(np.abs(shape))
    runs = fa = miss = 0
    for s in range(0, N, step):
        c = np.zeros(PRE + s + shape.size + POST)
        c[PRE + s:PRE + s + shape.size] = shape
        c /= np.max(np.abs(c) / reference_limit(c))
        noise = 1e-5 * np.random.default_rng(s).standard_normal(c.size)
        runs += 1
        fa += alarms(0.95 * c + noise) > 0
        miss += alarms(1.05 * c + noise) == 0
    return family, runs, fa, miss


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--step", type=int, default=3, help="every STEP-th sample phase of the chunk")
    ap.add_argument("--workers", type=int, default=2)
    args = ap.parse_args()
    cat = catalogue()
    print(f"{len(cat)} shapes × {len(range(0, N, args.step))} chunk phases, at 0.95 and 1.05 of the table ...", flush=True)
    fam = {}
    with ProcessPoolExecutor(args.workers) as ex:
        for i, (family, runs, fa, miss) in enumerate(ex.map(run_shape, [(f, s, args.step) for f, s in cat])):
            st = fam.setdefault(family, [0, 0, 0])
            st[0] += runs
            st[1] += fa
            st[2] += miss
            if (i + 1) % 20 == 0:
                print(f"  {i + 1} of {len(cat)} shapes", flush=True)
    print(f"{'family':20s} {'runs':>6s} {'alarm at 0.95':>14s} {'none at 1.05':>13s}")
    for f, (r, fa, mi) in fam.items():
        print(f"{f:20s} {r:6d} {fa:14d} {mi:13d}")
    res = {"runs": sum(v[0] for v in fam.values()), "false_alarms_0_95": sum(v[1] for v in fam.values()),
           "missed_1_05": sum(v[2] for v in fam.values()), "step": args.step,
           "families": {f: {"runs": r, "false_alarms_0_95": fa, "missed_1_05": mi} for f, (r, fa, mi) in fam.items()}}
    print(json.dumps(res))


if __name__ == "__main__":
    main()
