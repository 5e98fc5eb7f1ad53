"""KB weighting and KB_F against DIN 45669-1 / DIN 4150-2, with independently typed oracles."""
import math

import numpy as np
import pytest

from railvib.signal.meter import VibrationMeter, analyze_record
from railvib.standards import din4150_2, din45669_1


def sine(f_hz, amp_m_s, duration_s, fs_hz, phase=0.3):
    t = np.arange(int(round(duration_s * fs_hz))) / fs_hz
    return amp_m_s * np.sin(2 * np.pi * f_hz * t + phase)


def analogue_gain(f):
    """|H| typed from the formula in DIN 45669-1 / standards.md, independent of the code."""
    return 1.0 / math.sqrt((1 + (0.8 / f) ** 4) * (1 + (0.8 * f / 80.0) ** 4) * (1 + (5.6 / f) ** 2))


@pytest.mark.parametrize("fs_hz", [1024.0, 2048.0, 4096.0])
def test_din45669_reference_indication_16hz(fs_hz):
    """A 1 mm/s sine at 16 Hz reads KB_F 0.667 and KB_Fmax 0.680 (±4 %)."""
    r = analyze_record(sine(16.0, 1e-3, 20.0, fs_hz), fs_hz)["ch0"]
    assert r.kb_fmax == pytest.approx(0.680, rel=0.04)
    # KB_F oscillates around its mean; its r.m.s. over the settled part is the indication
    m = VibrationMeter(fs_hz, ["z"])
    v = sine(16.0, 1e-3, 20.0, fs_hz)
    kbf = []
    for chunk in np.array_split(v, 400):
        m.feed(chunk)
        kbf.append(m.results()["z"].kb_f_now)
    assert np.mean(kbf[100:]) == pytest.approx(0.667, rel=0.04)
    # and tighter, against the analytic values: mean KB_F = |H|/√2, max = with the 2f ripple
    gain = analogue_gain(16.0)
    ripple = 1.0 / math.sqrt(1.0 + (2 * math.pi * 32.0 * 0.125) ** 2)
    assert r.kb_fmax == pytest.approx(gain / math.sqrt(2) * math.sqrt(1 + ripple), rel=0.01)


@pytest.mark.parametrize("f_hz", [2.0, 4.0, 5.6, 8.0, 16.0, 31.5, 50.0, 63.0, 80.0, 100.0])
def test_steady_kbf_matches_analogue_gain_over_root2(f_hz):
    """For a steady sine, the cycle-averaged KB_F² is |H(f)|²/2 per (mm/s)²."""
    fs = 2048.0
    v = sine(f_hz, 1e-3, 12.0, fs)
    kb = np.asarray(v) * 1e3
    from scipy import signal
    y = signal.sosfilt(din45669_1.weighting_sos(fs), kb)
    settled = y[int(6 * fs):]
    n_per = int(round(fs / f_hz * round(f_hz * 4))) if f_hz >= 1 else settled.size
    rms = math.sqrt(np.mean(settled[:n_per] ** 2))
    assert rms == pytest.approx(analogue_gain(f_hz) / math.sqrt(2), rel=0.01)


@pytest.mark.parametrize("fs_hz", [1000.0, 1024.0, 2048.0, 4096.0, 8192.0])
def test_din45669_digital_matches_analogue_within_1_percent(fs_hz):
    f = np.geomspace(0.5, 100.0, 400)
    from scipy import signal
    _, h = signal.sosfreqz(din45669_1.weighting_sos(fs_hz), worN=f, fs=fs_hz)
    ref = np.array([analogue_gain(x) for x in f])
    assert np.max(np.abs(np.abs(h) / ref - 1)) < 0.01


def test_sample_rate_below_200hz_is_refused():
    with pytest.raises(ValueError, match="200 Hz"):
        analyze_record(np.zeros(1000), 199.0)


def test_kbf_step_response_is_the_exponential_running_rms():
    """KB_F² of a switched-on steady signal rises as 1 − exp(−t/τ) (τ = 0.125 s)."""
    fs = 4096.0
    v = sine(40.0, 1e-3, 3.0, fs, phase=0.0)
    m = VibrationMeter(fs, ["z"])
    n_tau = int(0.125 * fs)
    m.feed(v[:n_tau])
    kbf_tau = m.results()["z"].kb_f_now
    m.feed(v[n_tau:])
    kbf_end = m.results()["z"].kb_f_now
    assert (kbf_tau / kbf_end) ** 2 == pytest.approx(1 - math.exp(-1), abs=0.03)


# ------------------------------------------------------------------------------ chunking
def test_chunk_size_invariance_of_every_metric():
    fs = 1024.0
    rng = np.random.default_rng(45669)
    n = int(70 * fs)
    t = np.arange(n) / fs
    v = np.vstack([
        2e-4 * rng.standard_normal(n) + 3e-3 * np.exp(-((t - 40) / 0.5) ** 2) * np.sin(2 * np.pi * 12 * t),
        1e-3 * np.sin(2 * np.pi * 23 * t) * (t > 31),
    ])
    whole = analyze_record(v, fs, ["a", "b"])
    for sizes in ([1] * 3000 + [n], [7, 1023, 4096, 50000], [int(0.05 * fs)]):
        m = VibrationMeter(fs, ["a", "b"])
        i, k = 0, 0
        while i < n:
            step = sizes[min(k, len(sizes) - 1)]
            m.feed(v[:, i:i + step])
            i += step
            k += 1
        part = m.results()
        for ch in ("a", "b"):
            w, p = whole[ch], part[ch]
            for attr in ("ppv_m_s", "kb_fmax", "kb_ftm", "vdb_max", "dominant_frequency_hz", "kb_f_now",
                         "peak_time_s"):
                assert getattr(p, attr) == pytest.approx(getattr(w, attr), rel=1e-9), (ch, attr, sizes[:3])
            assert p.cycle_maxima == pytest.approx(w.cycle_maxima, rel=1e-9)


# ------------------------------------------------------------------------------ cycles
def test_kb_ftm_uses_complete_cycles_and_the_0_1_rule():
    fs = 512.0
    n30 = int(30 * fs)
    # cycle 1: 16 Hz sine of 1 mm/s (KB_FTi ≈ 0.68) then 5 s quiet, so KB_F has decayed (e^-40)
    # before cycle 2, which is tiny (≤ 0.1 → counts as 0 but counts in N); a partial 3rd cycle
    v = np.concatenate([sine(16, 1e-3, 25, fs), np.zeros(int(5 * fs)), sine(16, 1e-5, 30, fs),
                        sine(16, 5e-3, 10, fs)])
    r = analyze_record(v, fs)["ch0"]
    assert len(r.cycle_maxima) == 2
    k1 = r.cycle_maxima[0]
    assert r.cycle_maxima[1] < 0.1
    assert r.kb_ftm == pytest.approx(math.sqrt(k1 ** 2 / 2), rel=1e-12)
    assert r.kb_fmax > 3.0  # the partial third cycle counts for KB_Fmax, not for KB_FTm
    assert n30 == 30 * 512


def test_kb_ftm_function_literal_example():
    # KB_FTi = 0.5, 0.05, 0.3 → sqrt((0.25 + 0 + 0.09)/3)
    assert din4150_2.kb_ftm([0.5, 0.05, 0.3]) == pytest.approx(math.sqrt(0.34 / 3))
    assert math.isnan(din4150_2.kb_ftm([]))


def test_gap_voids_its_cycle():
    fs = 256.0
    m = VibrationMeter(fs, ["z"])
    m.feed(sine(16, 1e-3, 20, fs))
    m.skip(int(5 * fs))                 # gap inside cycle 0
    m.feed(sine(16, 1e-3, 35, fs))      # completes cycle 1 (30..60 s)
    r = m.results()["z"]
    assert len(r.cycle_maxima) == 1 and r.duration_s == pytest.approx(60.0)


# ------------------------------------------------------------------------------ Table 1 and procedure
TABLE_1_RETYPED = {  # DIN 4150-2:1999 Table 1, typed again from standards.md
    ("industrial", "day"): (0.4, 6, 0.2), ("industrial", "night"): (0.3, 0.6, 0.15),
    ("commercial", "day"): (0.3, 6, 0.15), ("commercial", "night"): (0.2, 0.4, 0.1),
    ("mixed", "day"): (0.2, 5, 0.1), ("mixed", "night"): (0.15, 0.3, 0.07),
    ("residential", "day"): (0.15, 3, 0.07), ("residential", "night"): (0.1, 0.2, 0.05),
    ("special", "day"): (0.1, 3, 0.05), ("special", "night"): (0.1, 0.15, 0.05),
}


@pytest.mark.parametrize("key", sorted(TABLE_1_RETYPED))
def test_table_1_and_the_tram_factor(key):
    au, ao, ar = TABLE_1_RETYPED[key]
    g = din4150_2.limits(key[0], key[1], "general")
    assert (g.a_u, g.a_o, g.a_r, g.a_o_is_criterion) == (au, ao, ar, True)
    t = din4150_2.limits(key[0], key[1], "surface_tram")
    assert (t.a_u, t.a_o, t.a_r, t.a_o_is_criterion) == pytest.approx((1.5 * au, ao, 1.5 * ar, False))
    r = din4150_2.limits(key[0], key[1], "rail")
    assert (r.a_u, r.a_r, r.a_o_is_criterion) == (au, ar, False)


def test_procedure_every_branch():
    gen = din4150_2.limits("residential", "day", "general")     # 0.15 / 3 / 0.07
    assert din4150_2.assess(0.10, 0.5, gen).verdict == "met"                 # <= A_u
    assert din4150_2.assess(3.5, 0.01, gen).verdict == "not met"             # > A_o
    assert din4150_2.assess(1.0, 0.05, gen).verdict == "met"                 # between, KB_FTr <= A_r
    assert din4150_2.assess(1.0, 0.08, gen).verdict == "not met"             # between, KB_FTr > A_r
    assert din4150_2.assess(1.0, math.nan, gen).verdict == "undetermined"   # no complete cycle
    tram = din4150_2.limits("residential", "day", "surface_tram")            # 0.225 / - / 0.105
    assert din4150_2.assess(0.2, 0.5, tram).verdict == "met"                 # tram factor on A_u
    assert din4150_2.assess(3.5, 0.1, tram).verdict == "met"                 # A_o not decisive for rail
    assert din4150_2.assess(3.5, 0.11, tram).verdict == "not met"
    night = din4150_2.limits("residential", "night", "surface_tram")
    a = din4150_2.assess(0.9, 0.05, night, period="night", cycle_maxima=[0.2, 0.65])
    assert a.verdict == "met" and a.investigate
    assert not din4150_2.assess(0.9, 0.05, night, period="night", cycle_maxima=[0.55]).investigate
    assert not din4150_2.assess(0.9, 0.05, tram, period="day", cycle_maxima=[0.9]).investigate


def test_kb_ftr_from_exposure_and_trains_per_hour():
    # one train class, one 30 s cycle per train, n = 12 per hour by day: sqrt(16·12·30 s / 16 h) KB_FTm
    k = 0.4
    by_exposure = din4150_2.kb_ftr([k], [16 * 12 * 30.0], "day")
    assert by_exposure == pytest.approx(k * math.sqrt(12 / 120))
    assert din4150_2.kb_ftr_trains(k, 12) == pytest.approx(by_exposure)
    assert din4150_2.kb_ftr([k], [8 * 12 * 30.0], "night") == pytest.approx(k * math.sqrt(12 / 120))
    with pytest.raises(ValueError):
        din4150_2.kb_ftr([k], [17 * 3600.0], "day")


@pytest.mark.parametrize("f_c_hz, fs_hz", [(0.8, 2048.0), (1.0, 200.0), (4.0, 1000.0)])
def test_one_highpass_design_is_scipys_digital_butterworth(f_c_hz, fs_hz):
    """The pre-warped bilinear Butterworth equals scipy's own digital design (which pre-warps at the
    corner too), and is -3.01 dB at the corner: the PPV high-pass, the band limit and the calibration
    chains share this one design."""
    from scipy import signal
    ours = din45669_1.butterworth_highpass_sos(f_c_hz, fs_hz)
    ref = signal.butter(2, f_c_hz, "highpass", fs=fs_hz, output="sos")
    f = np.array([0.1, 0.5, 1.0, 2.0, 10.0]) * f_c_hz
    _, h1 = signal.sosfreqz(ours, worN=f, fs=fs_hz)
    _, h2 = signal.sosfreqz(ref, worN=f, fs=fs_hz)
    assert np.allclose(h1, h2, rtol=1e-9, atol=1e-12)
    assert 20 * np.log10(abs(h1[2])) == pytest.approx(-10 * np.log10(2), abs=1e-6)
    with pytest.raises(ValueError, match="high-pass corner"):
        din45669_1.butterworth_highpass_sos(-3.0, fs_hz)


def test_indicative_kb_below_200_hz():
    """A Raspberry Shake samples at 100 Hz: the indicative chain (low-pass moved to 0.4·fs = 40 Hz)
    reads a 1 mm/s 16 Hz sine as the reference indication 0.667 times the 40 Hz 2-pole low-pass
    gain at 16 Hz, 1/sqrt(1 + (16/40)^4) = 0.9874, within the reference tolerance of 4 %; without
    the option the meter gives NaN; below 50 Hz there is no indicative value."""
    fs = 100.0
    t = np.arange(int(20 * fs)) / fs
    v = 1e-3 * np.sin(2 * np.pi * 16.0 * t)
    res = analyze_record(v, fs, ["z"], allow_low_rate=True, indicative_kb=True)["z"]
    assert res.kb_f_now == pytest.approx(0.667 / math.sqrt(1 + (16 / 40) ** 4), rel=0.04)
    m = VibrationMeter(fs, ["z"], allow_low_rate=True, indicative_kb=True)
    assert m.kb_indicative and m.kb_valid
    assert math.isnan(analyze_record(v, fs, ["z"], allow_low_rate=True)["z"].kb_fmax)
    assert not VibrationMeter(40.0, ["z"], allow_low_rate=True, indicative_kb=True).kb_valid
    assert din45669_1.INDICATIVE_NOTE == "indicative (fs < 200 Hz)"


@pytest.mark.parametrize("chain", ["as designed", "any biquads"])
def test_meter_equals_the_plain_scipy_chain(chain):
    """KB_Fmax and its time, the 30 s cycle maxima, PPV and the 1 s r.m.s. maximum of 24 noisy
    channels with bursts equal scipy's sosfilt/lfilter and numpy's running sums. "any biquads":
    a chain without the designed coefficients' identities takes the kernel's general path."""
    from scipy import signal
    fs, n_ch = 2048.0, 24
    rng = np.random.default_rng(7)
    n = int(65 * fs)
    v = 2e-5 * rng.standard_normal((n_ch, n))
    t = np.arange(int(6 * fs)) / fs
    for start_s in (5.0, 40.0):
        i = int(start_s * fs)
        v[:, i:i + t.size] += 1e-3 * np.exp(-((t - 3) / 1.0) ** 2) * np.sin(2 * np.pi * rng.uniform(5, 60, (n_ch, 1)) * t)
    sos = din45669_1.weighting_sos(fs)
    m = VibrationMeter(fs, [f"c{i}" for i in range(n_ch)])
    if chain == "any biquads":
        sos = sos.copy()
        sos[0, 1] *= 1.0 + 1e-6
        m._all_sos = np.ascontiguousarray(sos)
    for i in range(0, n, 3000):
        m.feed(v[:, i:i + 3000])
    res = m.results()
    a = math.exp(-1.0 / (fs * din4150_2.TAU_S))
    kb2 = signal.lfilter([1.0 - a], [1.0, -a], signal.sosfilt(sos, v * 1e3, axis=1) ** 2, axis=1)
    n_c = int(round(din4150_2.CYCLE_S * fs))
    win = int(fs)
    c2 = np.concatenate([np.zeros((n_ch, 1)), np.cumsum(v ** 2, axis=1)], axis=1)
    ms_max = np.max(c2[:, win:] - c2[:, :-win], axis=1) / win
    for i, r in enumerate(res.values()):
        assert r.kb_fmax == pytest.approx(math.sqrt(kb2[i].max()), rel=1e-12)
        assert r.kb_fmax_time_s == np.argmax(kb2[i]) / fs
        assert r.cycle_maxima == pytest.approx(np.sqrt(kb2[i, :2 * n_c].reshape(2, n_c).max(axis=1)), rel=1e-12)
        assert r.ppv_m_s == np.abs(v[i]).max()
        assert r.peak_time_s == np.argmax(np.abs(v[i])) / fs
        assert 10 ** (r.vdb_max / 10) == pytest.approx(ms_max[i] / 2.54e-8 ** 2, rel=1e-9)
