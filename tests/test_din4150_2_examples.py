"""DIN 4150-2 (1999) decided as the standard decides: its Annex C worked examples with their printed
numbers, Annex D's reading of Figure D.1, the rules of 5.4 (uncertainty), printed precision,
rest hours and the underground rail night value; and tests that pin the constants the rest of the
suite leaves loose (τ, the 0.1 rule, the VdB reference) with values typed from the standards, not
read from the module.

The printed numbers are those of the standard's examples as an independent open implementation
(jmrplens/phonometry, tests pinned to the printed examples) reports them; our code was not fitted
to them.
"""
import math

import numpy as np
import pytest

from railvib.signal.meter import VibrationMeter, analyze_record
from railvib.standards import din4150_2, din4150_3

HOUR = 3600.0


def test_annex_c_example_1_kb_fmax_below_a_u_is_met():
    """C.1: KB_Fmax 0.25 against A_u 0.3 (commercial area, day): met on A_u, KB_FTr not needed."""
    a = din4150_2.assess(0.25, math.nan, din4150_2.limits("commercial", "day", "general"))
    assert a.verdict == "met" and "A_u" in a.reason and not a.within_uncertainty


def test_annex_c_example_2_admissible_exposure():
    """C.2: KB_FTm 0.23 against A_r 0.07 by day leaves T_e = 1.48 h (Formula 4b turned round)."""
    t_e = (0.07 / 0.23) ** 2 * 16 * HOUR
    assert round(t_e / HOUR, 2) == 1.48
    assert din4150_2.kb_ftr([0.23], [t_e], "day") == pytest.approx(0.07)


def test_annex_c_example_3_within_the_15_percent_uncertainty_is_met_as_a_rule():
    """C.3: KB_Fmax 0.17 against A_u 0.15 (mixed area, night): inside the 15 % of 5.4, "met as a rule";
    0.18 is outside it and goes on to KB_FTr against A_r 0.07."""
    lim = din4150_2.limits("mixed", "night", "general")
    assert (lim.a_u, lim.a_r) == (0.15, 0.07)
    a = din4150_2.assess(0.17, math.nan, lim, period="night")
    assert a.verdict == "met" and a.within_uncertainty and "uncertainty" in a.reason
    b = din4150_2.assess(0.18, 0.18, lim, period="night")
    assert b.verdict == "not met" and not b.within_uncertainty
    strict = din4150_2.assess(0.17, 0.18, lim, period="night", uncertainty_rule=False)
    assert strict.verdict == "not met"
    # exactly 15 % above (0.46 against 0.4) is inside, whichever way the binary product falls
    assert din4150_2.assess(0.46, math.nan, din4150_2.limits("industrial", "day", "general")).within_uncertainty


def test_annex_c_example_4_two_hammers_compared_at_the_printed_precision():
    """C.4: 6 h at KB_FTm 0.16 and 1.5 h at 0.39 over 16 h give KB_FTr 0.154, written 0.15: met at
    A_r 0.15 (commercial area, day), although the float is above 0.15."""
    kb_ftr = din4150_2.kb_ftr([0.16, 0.39], [6 * HOUR, 1.5 * HOUR], "day")
    assert round(kb_ftr, 2) == 0.15 and kb_ftr > 0.15
    a = din4150_2.assess(0.47, kb_ftr, din4150_2.limits("commercial", "day", "general"))
    assert a.verdict == "met" and "A_r" in a.reason
    # 0.155 is written 0.16, as a hand rounds: not met
    assert din4150_2.assess(0.47, 0.155, din4150_2.limits("commercial", "day", "general")).verdict == "not met"


def test_annex_c_example_5_rest_hours_count_twice():
    """C.5: the same hammers, hammer b in the rest hours (Formula 5): KB_FTr 0.20 > A_r 0.15."""
    kb_ftr = din4150_2.kb_ftr([0.16, 0.39], [6 * HOUR, 1.5 * HOUR], "day", in_rest_hours=[False, True])
    assert round(kb_ftr, 2) == 0.20


def test_annex_c_example_6_met_on_a_u_although_kb_ftr_would_exceed_a_r():
    """C.6: hammer a) at KB_Fmax 0.23 against A_u 0.3: met on A_u; with the rest hours KB_FTr would be
    0.18 > A_r 0.15 (12 h + 4 h rest hours at 0.16)."""
    lim = din4150_2.limits("commercial", "day", "general")
    kb_ftr = din4150_2.kb_ftr([0.16, 0.16], [12 * HOUR, 4 * HOUR], "day", in_rest_hours=[False, True])
    assert round(kb_ftr, 2) == 0.18 and kb_ftr > lim.a_r
    assert din4150_2.assess(0.23, kb_ftr, lim).verdict == "met"


def test_annex_c_example_8_railway_over_a_10_minute_record():
    """C.8: the 20 clock cycles of a 10 min record with passage maxima 0.92, 0.6, 0.2, 0.9, 0.24 give
    KB_FTm 0.325 (the passage maxima alone: 0.318, the 0.2 and 0.24 entering too is what the 0.1
    rule allows); residential area, day, rail: not met (KB_FTr 0.325 > A_r 0.07)."""
    maxima = [0.92, 0.6, 0.2, 0.9, 0.24] + [0.0] * 15
    assert round(din4150_2.kb_ftm(maxima), 3) == 0.325
    assert round(din4150_2.kb_ftm([0.92, 0.6, 0.9] + [0.0] * 17), 3) == 0.318
    a = din4150_2.assess(0.92, 0.325, din4150_2.limits("residential", "day", "rail"))
    assert a.verdict == "not met" and "A_r" in a.reason


def test_annex_d_figure_d1_trains_per_hour():
    """Annex D reads Figure D.1 at 7 trains per hour for A_r 0.05 and 14 for 0.07, KB_FTm 0.2."""
    assert din4150_2.kb_ftr_trains(0.2, 7) <= 0.05 < din4150_2.kb_ftr_trains(0.2, 8)
    assert din4150_2.kb_ftr_trains(0.2, 14) <= 0.07 < din4150_2.kb_ftr_trains(0.2, 15)


def test_tram_values_are_compared_at_three_decimals():
    """6.5.3.3: A_r 0.05 × 1.5 = 0.075 (residential, night) carries three decimals: 0.0754 keeps to
    it, 0.0755 (written 0.076) does not."""
    lim = din4150_2.limits("residential", "night", "surface_tram")
    assert lim.a_r == 0.075
    assert din4150_2.assess(0.9, 0.0754, lim, period="night").verdict == "met"
    assert din4150_2.assess(0.9, 0.0755, lim, period="night").verdict == "not met"


def test_night_investigation_values_surface_and_underground():
    """6.5.3.5: a night KB_FTi above 0.6 on a surface line (any area), above 0.3 on an underground
    line in mixed, residential and special areas, asks to investigate; it is no verdict."""
    surface = din4150_2.limits("industrial", "night", "rail")
    assert surface.investigate_above == 0.6
    under = din4150_2.limits("residential", "night", "underground_rail")
    assert under.investigate_above == 0.3 and not under.a_o_is_criterion
    assert din4150_2.limits("commercial", "night", "underground_rail").investigate_above is None
    assert din4150_2.limits("residential", "day", "underground_rail").investigate_above is None
    a = din4150_2.assess(0.9, 0.04, under, period="night", cycle_maxima=[0.35])
    assert a.investigate and a.verdict == "met"
    assert not din4150_2.assess(0.9, 0.04, surface, period="night", cycle_maxima=[0.35]).investigate


def test_rest_hours_of_the_day():
    """3.7.4: 06–07 and 19–22 on working days, the whole day on Sundays and holidays; not at night;
    and only sources other than road and rail weight them."""
    assert [din4150_2.in_rest_hours(h) for h in (5.5, 6.5, 7.0, 18.9, 19.0, 21.9, 22.0)] == \
        [False, True, False, False, True, True, False]
    assert din4150_2.in_rest_hours(12.0, sunday_or_holiday=True)
    assert not din4150_2.in_rest_hours(23.0, sunday_or_holiday=True)
    with pytest.raises(ValueError, match="night has none"):
        din4150_2.kb_ftr([0.2], [HOUR], "night", in_rest_hours=[True])
    assert din4150_2.limits("mixed", "day", "general").rest_hours_weighted
    for src in ("road", "rail", "surface_tram", "underground_rail"):
        assert not din4150_2.limits("mixed", "day", src).rest_hours_weighted


# ---------------------------------------------------------------- constants the suite left loose
def test_tau_is_pinned_by_the_free_decay_of_kb_f():
    """After a tone stops, KB² is zero and KB_F² decays exactly as exp(−t/τ) with τ = 0.125 s (DIN
    4150-2 "Fast"): τ read off the meter's own KB_F 0.2 s and 0.6 s after the stop, to 0.5 %."""
    fs = 4096.0
    n_on = int(2.0 * fs)
    t = np.arange(n_on) / fs
    m = VibrationMeter(fs, ["z"])
    m.feed(1e-3 * np.sin(2 * np.pi * 63.0 * t))
    m.feed(np.zeros(int(0.2 * fs)))
    k1 = float(m.kb_f_now[0])
    m.feed(np.zeros(int(0.4 * fs)))
    k2 = float(m.kb_f_now[0])
    tau = 0.4 / math.log(k1 ** 2 / k2 ** 2)
    assert tau == pytest.approx(0.125, rel=0.005)


def test_the_0_1_rule_just_above_and_just_below():
    """Formula 3: a cycle maximum at or below 0.1 enters KB_FTm as 0 (but counts in N); 0.101 enters."""
    assert din4150_2.kb_ftm([0.1, 0.3]) == pytest.approx(math.sqrt(0.09 / 2), rel=1e-12)
    assert din4150_2.kb_ftm([0.099, 0.3]) == pytest.approx(math.sqrt(0.09 / 2), rel=1e-12)
    assert din4150_2.kb_ftm([0.101, 0.3]) == pytest.approx(math.sqrt((0.101 ** 2 + 0.09) / 2), rel=1e-12)


def test_vdb_of_a_known_sine_to_a_hundredth_of_a_db():
    """FTA: VdB = 20 lg(v_rms / 1 µin/s), 1 µin/s = 2.54e-8 m/s: a 1 mm/s sine at 20 Hz reads
    20 lg(7.0711e-4 / 2.54e-8) = 88.893 dB."""
    fs = 2048.0
    t = np.arange(int(3 * fs)) / fs
    res = analyze_record(1e-3 * np.sin(2 * np.pi * 20.0 * t), fs, ["z"])["z"]
    assert res.vdb_max == pytest.approx(20 * math.log10(1e-3 / math.sqrt(2) / 2.54e-8), abs=0.01)
    assert res.vdb_max == pytest.approx(88.893, abs=0.01)


# ---------------------------------------------------------------- DIN 4150-3 (1999) tables
def test_din4150_3_long_term_only_at_the_top_floor_and_the_line_3_slab_note():
    """Table 3 prints long-term values for the top floor (horizontal) only; floor slabs (5.2) have the
    short-term 20 mm/s, with the note that line 3 may need a lower value."""
    with pytest.raises(ValueError, match="no long-term guideline value at the floor slab"):
        din4150_3.guideline_mm_s(30, 2, "floor_slab", "long_term")
    assert din4150_3.assess(5.0, 30, 3, "floor_slab").notes == (din4150_3.FLOOR_SLAB_LINE_3_NOTE,)
    assert din4150_3.assess(5.0, 30, 2, "floor_slab").notes == ()


# ---------------------------------------------------------------- E DIN 4150-2:2023-08 (draft)
from railvib.standards import din4150_2_2023 as d23  # noqa: E402

# Table B.1 of the draft (Annex B example 8): clock maxima of the 47 passages, one per passage
METRO_NORTH = [0.017, 0.036, 0.024, 0.035, 0.025, 0.036, 0.035, 0.037, 0.041, 0.042, 0.068, 0.040, 0.022, 0.025]
METRO_SOUTH = [0.076, 0.034, 0.025, 0.054, 0.033, 0.018, 0.033, 0.060, 0.019, 0.092, 0.030, 0.019, 0.024, 0.058]
TRAM_EAST = [0.379, 0.369, 0.348, 0.288, 0.270, 0.549, 0.320, 0.290, 0.663]
TRAM_WEST = [0.649, 0.717, 0.658, 0.508, 0.423, 0.332, 0.735, 0.363, 0.441, 0.663]


def test_draft_table_1_and_table_2():
    """The draft's Table 1 differs in one cell (mixed area, night A_u 0.10); Table 2's α values."""
    assert d23.limits("mixed", "night", rail=False).a_u == 0.10
    changed = [k for k in d23.TABLE_1 if d23.TABLE_1[k] != din4150_2.TABLE_1[k]]
    assert changed == [(din4150_2.Area.MIXED, "night")]
    assert (d23.train_weighting("tram_metro"), d23.train_weighting("tram_metro", "underground"),
            d23.train_weighting("s_bahn"), d23.train_weighting("passenger"), d23.train_weighting("freight"),
            d23.train_weighting("freight_long")) == (0.7, 1.0, 0.8, 0.9, 1.0, 1.3)


def test_draft_example_8_formulae_5_7_8():
    """B.8: KB_FTm,Zug 0.037, 0.047, 0.406, 0.568 and KB_Fmax,Zug 0.055, 0.070, 0.609, 0.851
    (formed from the unrounded r.m.s.)."""
    k = [d23.category_kb_ftm(c) for c in (METRO_NORTH, METRO_SOUTH, TRAM_EAST, TRAM_WEST)]
    assert [round(x, 3) for x in k] == [0.037, 0.047, 0.406, 0.568]
    assert [round(1.5 * x, 3) for x in k] == [0.055, 0.070, 0.609, 0.851]
    assert round(d23.railway_kb_fmax(k), 3) == 0.851


def test_draft_example_8_formula_6_and_the_verdict():
    """B.8: 144 metros per track (α 1, below 0.1: zero) and 80 trams per track (α 0.7) by day give
    KB_FTr 0.0998 from the four-decimal r.m.s. values printed beside the formula (0.0997 from the
    passages); residential area: KB_Fmax 0.851 between A_u 0.15 and A_o 3, KB_FTr > A_r 0.07: not
    met. By night KB_Fmax exceeds A_o 0.2: not met on A_o."""
    k = [d23.category_kb_ftm(c) for c in (METRO_NORTH, METRO_SOUTH, TRAM_EAST, TRAM_WEST)]
    args = ([144, 144, 80, 80], [1.0, 1.0, 0.7, 0.7], "day")
    assert d23.railway_kb_ftr(k, *args) == pytest.approx(0.0997, abs=5e-5)
    assert d23.railway_kb_ftr([0.0365, 0.0468, 0.406, 0.568], *args) == pytest.approx(0.0998, abs=5e-5)
    day = d23.assess(d23.railway_kb_fmax(k), d23.railway_kb_ftr(k, *args), d23.limits("residential", "day"))
    assert day.verdict == "not met" and "A_r" in day.reason
    night = d23.assess(d23.railway_kb_fmax(k), math.nan, d23.limits("residential", "night"))
    assert night.verdict == "not met" and "A_o" in night.reason


def test_draft_example_9_formula_6_by_day_and_night():
    """B.9: existing line 28 regional (0.24, α 0.9) + 8 freight (0.44, α 1.0) by day: 0.039; with a
    second track and a third of the freight over 600 m (α 1.3): 0.046; by night over the 960 cycles
    6.5.3.2 fixes: 0.065 and 0.094 (the print divides by 920 and gets 0.066 and 0.096)."""
    assert round(d23.railway_kb_ftr([0.24, 0.44], [28, 8], [0.9, 1.0], "day"), 3) == 0.039
    cats = [0.24, 0.22, 0.44, 0.40, 0.44, 0.40]
    alpha = [0.9, 0.9, 1.0, 1.0, 1.3, 1.3]
    assert round(d23.railway_kb_ftr(cats, [17, 17, 4, 4, 2, 2], alpha, "day"), 3) == 0.046
    assert round(d23.railway_kb_ftr([0.24, 0.44], [12, 18], [0.9, 1.0], "night"), 3) == 0.065
    assert round(d23.railway_kb_ftr(cats, [7, 7, 12, 12, 6, 6], alpha, "night"), 3) == 0.094
    assert round(d23.railway_kb_fmax([0.24, 0.44]), 3) == 0.66


def test_draft_new_line_night_upper_value_and_no_uncertainty_shortcut():
    """6.5.3.5: 0.6 on the surface in any area; underground Table 1 in rows 1–2 (industrial 0.6,
    commercial 0.4) and 0.3 in rows 3–5. The draft has no 15 % shortcut: 0.17 against A_u 0.15 goes
    on to A_o and A_r."""
    assert d23.limits("residential", "night", new_line=True).a_o == 0.6
    assert d23.limits("industrial", "night", alignment="underground", new_line=True).a_o == 0.6
    assert d23.limits("commercial", "night", alignment="underground", new_line=True).a_o == 0.4
    assert d23.limits("residential", "night", alignment="underground", new_line=True).a_o == 0.3
    assert d23.limits("residential", "night").a_o == 0.2
    a = d23.assess(0.17, 0.1, d23.limits("industrial", "night", rail=False))  # 0.3 / 0.6 / 0.15 → met on A_u
    assert a.verdict == "met"
    b = d23.assess(0.17, 0.08, d23.limits("mixed", "day", rail=False))        # 0.2 → met on A_u
    assert b.verdict == "met"
    c = d23.assess(0.115, 0.08, d23.limits("mixed", "night", rail=False))     # A_u 0.10 exceeded, A_r 0.07
    assert c.verdict == "not met" and "A_r" in c.reason


def test_evaluation_settings_choose_the_edition():
    """``railvib analyze --edition 2023 --source rail --cycles passage --trains-per-hour 12``: one
    passage of KB_Fmax k is one interval, KB_Fmax assessed = 1.5 k, KB_FTr = 0.7 k sqrt(192/1920) for
    a tram (α 0.7, 12 trains an hour over 16 h); the 2023 draft refuses the 1999 tram factor and
    clock cycles for rail."""
    from railvib.evaluation import EvaluationSettings, evaluate
    fs = 2048.0
    t = np.arange(int(10 * fs)) / fs
    res = analyze_record(2e-3 * np.exp(-((t - 5) / 1.0) ** 2) * np.sin(2 * np.pi * 20 * t), fs, ["z"])["z"]
    k = res.kb_fmax
    e = evaluate(res, EvaluationSettings(edition="2023", source="rail", cycles="passage", trains_per_hour=12))
    d2 = e["din4150_2"]
    assert d2["edition"] == "2023" and d2["a_o_is_criterion"]
    assert d2["kb_fmax_assessed"] == pytest.approx(1.5 * k)
    assert d2["kb_ftr"] == pytest.approx(0.7 * k * math.sqrt(192 / 1920))
    with pytest.raises(ValueError, match="×1.5 rule"):
        EvaluationSettings(edition="2023", source="surface_tram", cycles="passage", trains_per_hour=12)
    with pytest.raises(ValueError, match="one interval per passage"):
        EvaluationSettings(edition="2023", source="rail")
    e99 = evaluate(res, EvaluationSettings(cycles="passage", trains_per_hour=12))["din4150_2"]
    assert e99["edition"] == "1999" and e99["kb_fmax_assessed"] == pytest.approx(k)


def test_ppv_after_the_band_limit_is_a_setting_and_says_so():
    """A 1 mm/s drift at 0.2 Hz under a 1 mm/s 20 Hz sine: unfiltered, PPV is their sum (~2 mm/s);
    after the DIN 45669-1 band limit the 0.8 Hz 2-pole high-pass passes the drift with
    (0.2/0.8)² / sqrt(1 + (0.2/0.8)^4) = 0.062, so PPV is 1 + 0.062 at most (and at least the
    sine's 0.999), once the filters have settled. Every result says which was taken."""
    from railvib.evaluation import EvaluationSettings, evaluate
    fs = 1024.0
    t = np.arange(int(60 * fs)) / fs
    v = 1e-3 * np.sin(2 * np.pi * 0.2 * t) + 1e-3 * np.sin(2 * np.pi * 20.0 * t)
    def steady(**kw):   # the interval after the filters' start-up (20 s)
        m = VibrationMeter(fs, ["z"], **kw)
        m.feed(v[:int(20 * fs)])
        m.take_interval()
        m.feed(v[int(20 * fs):])
        return m.take_interval()[0]["z"]
    raw, lim = steady(), steady(ppv_band_limit=True)
    assert raw.ppv_mm_s == pytest.approx(2.0, abs=0.01) and raw.ppv_filter == "unfiltered"
    assert 0.999 <= lim.ppv_mm_s <= 1.0 + 0.0624 and "band-limited 1–80 Hz" in lim.ppv_filter
    assert evaluate(lim, EvaluationSettings())["din4150_3"]["ppv_filter"] == lim.ppv_filter
