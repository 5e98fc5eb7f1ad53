"""Bounds that a mutation of their constant must break (issue 23 item 15): each test sits on both sides
of the bound, at values derived from what the bound stands for (int32, the longest number a field
may carry, IEC 61260 base-10 band edges, the fitted sine's start), not from the constant itself."""
import math

import numpy as np
import pytest
from scipy import signal

from railvib.acquisition.backends.serial_line import checksum, parse_line
from railvib.acquisition.backends.udp_shake import DatagramError, parse_datagram

INT32_MAX, INT32_MIN = 2147483647, -2147483648


@pytest.mark.parametrize("count, ok", [(INT32_MAX, True), (INT32_MIN, True), (INT32_MAX + 1, False),
                                       (INT32_MIN - 1, False)])
def test_udp_counts_are_int32(count, ok):
    """A Shake's counts are int32: 2^31 − 1 and −2^31 are counts, one past either is not (both
    parse paths: the plain one and the field-by-field one, forced by a space inside the braces)."""
    for text in (f"{{'EHZ', 1702461372.120, 5, {count}}}", f"{{ 'EHZ' , 1702461372.120 , 5 , {count} }} "):
        if ok:
            assert parse_datagram(text.encode())[2][-1] == count
        else:
            with pytest.raises(DatagramError, match="int32"):
                parse_datagram(text.encode())


def test_udp_numbers_are_at_most_24_characters():
    """The longest number a datagram field may carry: an epoch time with microseconds and a sign
    takes 18, an int32 count 11; 24 are allowed, 25 are not (a 25-character count of value 12)."""
    ok = "+" + "0" * 21 + "12"          # 24 characters
    assert len(ok) == 24 and parse_datagram(f"{{'EHZ', 1.0, {ok}}}".encode())[2][0] == 12
    bad = "+" + "0" * 22 + "12"         # 25
    with pytest.raises(DatagramError, match="25 characters; at most 24"):
        parse_datagram(f"{{'EHZ', 1.0, {bad}}}".encode())


def _line(body):
    return f"${body}*{checksum(body)}"


def test_serial_counts_are_int32_and_numbers_24_characters():
    assert parse_line(_line(f"RVD,0,1,{INT32_MIN}"))[1][1][0, 0] == INT32_MIN
    assert parse_line(_line(f"RVD,0,1,{INT32_MAX}"))[1][1][0, 0] == INT32_MAX
    for bad in (INT32_MAX + 1, INT32_MIN - 1):
        with pytest.raises(ValueError, match="int32"):
            parse_line(_line(f"RVD,0,1,{bad}"))
    assert parse_line(_line("RVD,0,1," + "0" * 22 + "12"))[1][1][0, 0] == 12        # 24 characters
    with pytest.raises(ValueError, match="25 characters; at most 24"):
        parse_line(_line("RVD,0,1," + "0" * 23 + "12"))


@pytest.mark.parametrize("centre_hz", [4.0, 31.5, 100.0, 315.0])
def test_third_octave_band_edges_are_iec_61260_base_10(centre_hz):
    """DIN 45672-2's third octaves (IEC 61260-1 base 10): edges f_m · 10^(±1/20); a Butterworth
    band-pass is 3.01 dB down at its design edges and flat at the centre."""
    from railvib.standards.din45672_2 import third_octave_sos
    fs = 2048.0
    lo, hi = centre_hz * 10 ** (-1 / 20), centre_hz * 10 ** (1 / 20)
    _, h = signal.sosfreqz(third_octave_sos(centre_hz, fs), worN=[lo, math.sqrt(lo * hi), hi], fs=fs)
    db = 20 * np.log10(np.abs(h))
    assert db[0] == pytest.approx(-3.01, abs=0.05) and db[2] == pytest.approx(-3.01, abs=0.05)
    assert db[1] == pytest.approx(0.0, abs=0.05)


def test_a_flank_whose_sine_began_elsewhere_is_not_believed():
    """railvib.signal.frequency.flank_frequency_hz: the flank of a 20 Hz sine, its half cycle said to
    start 0.1 of a quarter period before the sine's zero (believed: 20 Hz) and 0.3 before (not: a
    flank of noise or of a forced response bends like another sine than its half cycle's)."""
    from railvib.signal.frequency import flank_frequency_hz
    fs, f = 2048.0, 20.0
    w = 2 * math.pi * f
    t = np.arange(int(1.2 / w * fs) + 1) / fs
    flank = np.sin(w * t)
    quarter = (math.pi / 2) / w
    assert flank_frequency_hz(flank, fs, 0.0) == pytest.approx(f, rel=0.01)
    assert flank_frequency_hz(flank, fs, -0.1 * quarter) == pytest.approx(f, rel=0.01)
    assert math.isnan(flank_frequency_hz(flank, fs, -0.3 * quarter))
