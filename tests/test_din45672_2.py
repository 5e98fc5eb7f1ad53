"""DIN 45672-2 passage values against values derived by hand for constructed signals."""
import math

import numpy as np
import pytest
from scipy import signal

from railvib.standards import din45669_1, din45672_2 as d

FS = 2048.0


def burst(amp_m_s, f_hz, on_s, dur_s, total_s, fs=FS):
    t = np.arange(int(total_s * fs)) / fs
    return np.where((t >= on_s) & (t < on_s + dur_s), amp_m_s * np.sin(2 * np.pi * f_hz * (t - on_s)), 0.0)


def test_railway_working_range_band_limit():
    """4–315 Hz: 2-pole high-pass at 3.2 Hz and low-pass at 393.75 Hz, each −3.01 dB at its corner."""
    sos = din45669_1.band_limit_sos(8192.0, "railway")
    _, h = signal.sosfreqz(sos, worN=[3.2, 40.0, 393.75], fs=8192.0)
    db = 20 * np.log10(np.abs(h))
    # at each corner: −3.01 dB from that filter, the other contributes (3.2/393.75)^4-small
    assert db[0] == pytest.approx(-3.0103, abs=0.01) and db[2] == pytest.approx(-3.0103, abs=0.01)
    assert abs(db[1]) < 0.01
    with pytest.raises(ValueError, match="630 Hz"):
        din45669_1.band_limit_sos(500.0, "railway")


def test_stretches_and_rms_of_a_sine_burst():
    """A 10 s, 2 mm/s, 40 Hz burst in 30 s of quiet: v_F² rises as 1 − e^(−t/τ) and decays as
    e^(−t/τ), τ = 0.125 s, so it crosses 1/16 of its maximum τ·ln(16/15) after the start and
    τ·ln 16 after the end: T2 = 10 − 0.00807 + 0.34657 s (to 5 ms: in the first third of a 40 Hz
    cycle sin² is below its mean, which delays the first crossing); interval r.m.s. over T2 and T3
    from the burst's energy; v_E = A/√2 · sqrt(10 s / 3600 s) whatever the record's length."""
    a, dur = 2e-3, 10.0
    v = burst(a, 40.0, 8.0, dur, 30.0)
    ev = d.evaluate_passage(v, FS)
    tau = 0.125
    assert ev.t2_s == pytest.approx(dur - tau * math.log(16 / 15) + tau * math.log(16), abs=0.005)
    assert ev.t1_s == pytest.approx(4.0, abs=1 / FS) and ev.t3_s == pytest.approx(30.0, abs=1 / FS)
    assert ev.rms_t2_m_s == pytest.approx(a / math.sqrt(2) * math.sqrt(dur / ev.t2_s), rel=3e-3)
    assert ev.rms_t3_m_s == pytest.approx(a / math.sqrt(2) * math.sqrt(dur / 30.0), rel=3e-3)
    assert ev.v_e_m_s == pytest.approx(a / math.sqrt(2) * math.sqrt(dur / 3600.0), rel=3e-3)
    assert ev.l_ve_db == pytest.approx(20 * math.log10(a / math.sqrt(2) * math.sqrt(dur / 3600.0) / 5e-8), abs=0.03)
    assert ev.reference == "re 5e-8 m/s"
    # the same burst in a record twice as long has the same event value (energy over one hour)
    ev2 = d.evaluate_passage(burst(a, 40.0, 8.0, dur, 60.0), FS)
    assert ev2.v_e_m_s == pytest.approx(ev.v_e_m_s, rel=1e-3)


def test_t1_is_centred_on_the_maximum():
    """A tram-like burst with a triangular envelope A0 (1 − |t − t_c| / 10 s): T1 = 4 s around t_c
    (v_F peaks a little after the envelope), and its interval r.m.s. is
    A0/√2 · sqrt(mean over |u| <= 2 s of (1 − |u|/10)²) = A0/√2 · sqrt(1 − 0.2 + 4/300)."""
    t = np.arange(int(40 * FS)) / FS
    tc, a0 = 20.0, 3e-3
    v = a0 * np.clip(1 - np.abs(t - tc) / 10.0, 0, None) * np.sin(2 * np.pi * 31.0 * t)
    ev = d.evaluate_passage(v, FS)
    assert ev.t1_s == pytest.approx(4.0, abs=1 / FS)
    assert ev.t1_start_s == pytest.approx(tc - 2.0, abs=0.2)
    assert ev.rms_t1_m_s == pytest.approx(a0 / math.sqrt(2) * math.sqrt(1 - 0.2 + 4 / 300), rel=3e-3)


def test_a_short_passage_has_t1_equal_to_t2():
    ev = d.evaluate_passage(burst(1e-3, 40.0, 2.0, 1.5, 8.0), FS)
    assert ev.t1_s == ev.t2_s < 4.0


def test_third_octave_of_a_pure_tone():
    """A 1 mm/s tone at the 100 Hz band centre: the 100 Hz band reads 20 lg(0.7071e-3 / 5e-8) =
    83.01 dB (interval), its neighbours at least 10 dB less."""
    fc = 10 ** (20 / 10)   # exact base-10 centre of the 100 Hz band
    t = np.arange(int(12 * FS)) / FS
    interval, maximum = d.third_octave_levels(1e-3 * np.sin(2 * np.pi * fc * t), FS, (int(4 * FS), int(8 * FS)))
    expected = 20 * math.log10(1e-3 / math.sqrt(2) / 5e-8)
    assert interval[100] == pytest.approx(expected, abs=0.1)
    assert maximum[100] == pytest.approx(expected, abs=0.3)
    assert interval[80] < expected - 10 and interval[125] < expected - 10


def test_narrowband_lines_back_into_third_octaves():
    """The 1.25 Hz spectrum of the same tone, its 18 lines of the 100 Hz band added back: the tone's
    level to 0.2 dB; Table 1's line counts cover each band's width to within one line."""
    fc = 10 ** (20 / 10)
    t = np.arange(int(20 * FS)) / FS
    f, p = d.narrowband_psd(1e-3 * np.sin(2 * np.pi * fc * t), FS)
    assert f[1] - f[0] == pytest.approx(1.25, rel=1e-3)   # fs / round(fs / 1.25 Hz)
    bands = d.third_octaves_from_psd(f, p)
    assert bands[100] == pytest.approx(20 * math.log10(1e-3 / math.sqrt(2) / 5e-8), abs=0.2)
    for nom, fm in d.THIRD_OCTAVES_HZ.items():
        width = fm * (10 ** (1 / 20) - 10 ** (-1 / 20))
        assert abs(d.LINE_COUNTS[nom] * 1.25 - width) <= 1.25, nom


def test_energy_averages_of_a_class_of_passages():
    assert d.energy_average([1e-3, 3e-3]) == pytest.approx(math.sqrt(5e-6))
    assert d.level_energy_average([80.0, 80.0]) == pytest.approx(80.0)
    assert d.level_energy_average([80.0, 70.0]) == pytest.approx(10 * math.log10((1e8 + 1e7) / 2))


def test_bad_records_are_refused():
    with pytest.raises(ValueError, match="finite"):
        d.evaluate_passage(np.array([0.0, np.nan, 1.0]), FS)
    with pytest.raises(ValueError, match="1.25 Hz spectrum"):
        d.narrowband_psd(np.zeros(100), FS)
