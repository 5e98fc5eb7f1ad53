"""The comparison core without ROS: one alarm per episode, hysteresis, passages, bad chunks."""
import math

import numpy as np
import pytest

from railvib.evaluation import EvaluationSettings
from railvib.monitoring.comparator import ChunkIn, Comparator, ComparatorSettings
from railvib.signal.frequency import peak_half_cycle
from railvib.monitoring.episodes import ALARM, CLEAR, WARNING, Episode
from tests.helpers.records import burst

FS = 1024.0


def run(v, fs=FS, chunk_s=0.05, settings=None, sensor="geo1", axes=("z",), t0=1000.0, location=""):
    c = Comparator(settings)
    n = int(round(chunk_s * fs))
    v = np.atleast_2d(v)
    alarms, metrics, passages = [], [], []
    for k, i in enumerate(range(0, v.shape[1], n)):
        a, m, p = c.process(ChunkIn(sensor, t0 + i / fs, fs, list(axes), v[:, i:i + n], k, location=location))
        alarms += a
        metrics += m
        passages += p
    return c, alarms, metrics, passages


def din3(alarms):
    return [a for a in alarms if a.standard == "DIN 4150-3"]


def test_one_alarm_and_one_clear_for_a_burst_above_the_limit():
    t, v = burst(FS, 20.0, 8e-3, f_hz=8.0, at_s=8.0)  # 8 mm/s at 8 Hz > 5 mm/s (line 2, foundation)
    _, alarms, _, _ = run(v)
    d3 = din3(alarms)
    assert [a.severity for a in d3].count(ALARM) == 1 and [a.severity for a in d3].count(CLEAR) == 1
    alarm = next(a for a in d3 if a.severity == ALARM)
    assert alarm.limit == pytest.approx(5e-3) and alarm.frequency_hz == pytest.approx(8.0, rel=0.05)
    # stamped with the first sample above the limit, from the sample clock
    first = 1000.0 + np.argmax(np.abs(v) > 5e-3) / FS
    assert alarm.t_s == pytest.approx(first, abs=0.5 / FS)
    assert d3[-1].severity == CLEAR and d3[-1].value == pytest.approx(np.max(np.abs(v)), rel=1e-6)
    assert {a.episode_id for a in d3} == {alarm.episode_id}


def test_signal_below_the_limit_gives_no_din4150_3_event():
    t, v = burst(FS, 20.0, 3.5e-3, f_hz=8.0)   # 3.5 mm/s < 0.8 × 5 mm/s
    _, alarms, _, _ = run(v)
    assert din3(alarms) == []


def test_frequency_dependent_limit_no_alarm_for_7mm_s_at_40hz():
    t, v = burst(FS, 20.0, 7e-3, f_hz=40.0, width_s=0.4)  # limit at 40 Hz: 5 + 10·30/40 = 12.5 mm/s
    _, alarms, _, _ = run(v)
    assert all(a.severity != ALARM for a in din3(alarms))


def test_hovering_at_the_limit_does_not_flood():
    t = np.arange(int(30 * FS)) / FS
    amp = 5e-3 * (1 + 0.05 * np.sin(2 * np.pi * 0.7 * t))  # ±5 % around the limit for 30 s
    v = amp * np.sin(2 * np.pi * 8 * t)
    _, alarms, _, _ = run(v)
    d3 = din3(alarms)
    assert [a.severity for a in d3].count(ALARM) == 1 and [a.severity for a in d3].count(CLEAR) == 0


def test_top_floor_sensor_uses_its_own_location():
    t, v = burst(FS, 20.0, 8e-3, f_hz=8.0)   # above 5 (foundation) but below 15 mm/s (top floor, line 2)
    _, alarms, _, _ = run(v, location="top_floor")
    assert all(a.severity != ALARM for a in din3(alarms))


def test_din4150_2_general_rules_alarm_above_a_o():
    s = ComparatorSettings(evaluation=EvaluationSettings(source="general", area="residential", period="night"))
    t, v = burst(FS, 20.0, 1e-3, f_hz=16.0)   # KB_F ≈ 0.667·e^0 ≈ 0.67 > A_o 0.2 (night)
    _, alarms, _, _ = run(v, settings=s)
    d2 = [a for a in alarms if a.standard == "DIN 4150-2"]
    assert [a.severity for a in d2] == [WARNING, ALARM, CLEAR]


def test_passage_detected_with_measured_peaks():
    t, v = burst(FS, 20.0, 2e-3, f_hz=10.0, at_s=8.0)
    _, _, metrics, passages = run(v)
    assert len(passages) == 1
    p = passages[0]
    (sid, axis, ppv, kb), = p.sensors
    assert ppv == pytest.approx(np.max(np.abs(v)), rel=1e-6)
    assert 1000.0 + 5.0 < p.t_start_s < 1000.0 + 8.0 < p.t_end_s < 1000.0 + 12.0
    assert len(metrics) == pytest.approx(20, abs=1)
    assert all(m.t_end_s - m.t_start_s == pytest.approx(1.0, abs=0.06) for m in metrics)


def test_nan_chunk_is_excluded_and_counted():
    t, v = burst(FS, 10.0, 1e-3)
    v[5000] = np.nan
    c, _, _, _ = run(v)
    st = c.stats["geo1"]
    assert st.invalid_chunks == 1
    clean = v.copy()
    clean[5000] = 0.0
    r = c.sensors["geo1"].meter.results()["z"]
    assert math.isfinite(r.kb_fmax) and math.isfinite(r.ppv_m_s)


def test_lost_chunks_and_rate_change_are_reported():
    c = Comparator()
    z = np.zeros((1, 51))
    c.process(ChunkIn("g", 0.0, FS, ["z"], z, 0))
    c.process(ChunkIn("g", 3 * 51 / FS, FS, ["z"], z, 3))
    assert c.stats["g"].lost_chunks == 2
    c.process(ChunkIn("g", 1.0, 2048.0, ["z"], np.zeros((1, 102)), 4))
    assert c.stats["g"].rate_changes == 1 and "2048" in c.stats["g"].notes[-1]


def test_a_driver_restart_counts_the_chunks_lost_while_it_was_down_and_duplicates_are_not_judged_again():
    """Run 1: 100 chunks of 51 samples from t = 0; the driver restarts (new run_id, sequence 0 again)
    1 s after its last chunk ended: 1024 samples, ceil(1024 / 51) = 21 chunks lost."""
    c = Comparator()
    z = np.zeros((1, 51))
    for k in range(100):
        c.process(ChunkIn("g", k * 51 / FS, FS, ["z"], z, k, run_id=111))
    c.process(ChunkIn("g", 99 * 51 / FS, FS, ["z"], z, 99, run_id=111))     # a duplicate
    t_new = 100 * 51 / FS + 1.0
    for k in range(10):
        c.process(ChunkIn("g", t_new + k * 51 / FS, FS, ["z"], z, k, run_id=222))
    st = c.stats["g"]
    assert st.lost_across_restarts == 21 and st.lost_in_transport == 0 and st.lost_chunks == 21
    assert st.restarts == 1 and st.duplicates == 1 and st.chunks == 111
    assert c.sensors["g"].meter.results()["z"].ppv_m_s == 0.0


def test_unknown_sensor_is_reported_not_absorbed():
    c = Comparator(known_sensors=["geo1"])
    c.process(ChunkIn("intruder", 0.0, FS, ["z"], np.zeros((1, 51)), 0))
    assert c.unknown == {"intruder": 1} and "intruder" not in c.sensors


def test_low_sample_rate_evaluates_ppv_but_not_kb():
    fs = 100.0
    t, v = burst(fs, 20.0, 8e-3, f_hz=5.0)
    c, alarms, metrics, _ = run(v, fs=fs, chunk_s=0.25, settings=ComparatorSettings(indicative_kb=False))
    assert not c.stats["geo1"].kb_valid and "below 200 Hz" in c.stats["geo1"].notes[0]
    assert any(a.severity == ALARM for a in din3(alarms))
    assert all(math.isnan(m.axes[0]["kb_fmax"]) for m in metrics)


def test_low_sample_rate_gives_an_indicative_kb_flagged_in_every_output():
    """100 Hz (a Raspberry Shake): a 5 Hz sine of 1 mm/s amplitude has KB_F = 0.707 · |H_KB(5 Hz)|
    = 0.707 / sqrt(1 + (5.6/5)²) = 0.474 (steady state; the 40 Hz low-pass leaves 5 Hz untouched)."""
    fs = 100.0
    t = np.arange(int(30 * fs)) / fs
    v = 1e-3 * np.sin(2 * np.pi * 5.0 * t) * (t > 5) * (t < 15)
    c, alarms, metrics, passages = run(v, fs=fs, chunk_s=0.25)
    st = c.stats["geo1"]
    assert st.kb_valid and any("indicative (fs < 200 Hz)" in n for n in st.notes)
    kb = max(m.axes[0]["kb_fmax"] for m in metrics)
    ripple = 1 + 1 / math.sqrt(1 + (2 * 2 * math.pi * 5.0 * 0.125) ** 2)   # 2f ripple of the running mean square
    assert kb == pytest.approx(1.0 / math.sqrt(2) / math.sqrt(1 + (5.6 / 5.0) ** 2) * math.sqrt(ripple), rel=0.02)
    assert all(m.kb_note == "indicative (fs < 200 Hz)" for m in metrics)
    # KB 0.47 > A_u 0.225 (residential, day, surface tram): an indicative value raises no alarm unless asked
    assert kb > 0.225 and not [a for a in alarms if a.standard == "DIN 4150-2"]
    _c, asked, _m, _p = run(v, fs=fs, chunk_s=0.25, settings=ComparatorSettings(indicative_kb_alarms=True))
    d2 = [a for a in asked if a.standard == "DIN 4150-2"]
    assert d2 and all("indicative (fs < 200 Hz)" in a.text for a in d2)
    assert len(passages) == 1 and passages[0].kb_note == "indicative (fs < 200 Hz)"
    assert passages[0].speed_dict()["kb_note"] == "indicative (fs < 200 Hz)"


def test_local_frequency_of_a_sine():
    fs = 1000.0
    x = np.sin(2 * np.pi * 13.0 * np.arange(400) / fs + 0.3)
    k = int(np.argmax(np.abs(x[100:300]))) + 100
    assert peak_half_cycle(x, k, fs)[0] == pytest.approx(13.0, rel=0.01)


def line2_foundation_m_s(f_hz):
    """DIN 4150-3 Table 1, line 2 (dwellings), foundation, short-term: 5 mm/s to 10 Hz, 15 at 50, 20 at 100."""
    return 1e-3 * float(np.interp(f_hz, [1.0, 10.0, 50.0, 100.0], [5.0, 5.0, 15.0, 20.0]))


def din3_alarms_by_chunk(v, fs=2048.0, n=102, t0=100.0, severities=(ALARM,)):
    """Feed v [m/s] chunk by chunk (n samples, the live chunk length) → [(chunk index, DIN 4150-3
    event of one of ``severities``)]."""
    c = Comparator()
    out = []
    for k in range(v.size // n):
        a, _, _ = c.process(ChunkIn("geo1", t0 + k * n / fs, fs, ["z"], v[None, k * n:(k + 1) * n], k))
        out += [(k, x) for x in din3(a) if x.severity in severities]
    return out


def sine_onset_run(f_hz, amp, onset_at, fs=2048.0, n=102, seed=0):
    """Two cycles of a sine from phase 0 (noise 10 µm/s), placed so that its first sample above
    ``onset_at`` [m/s] is the sample ``d`` before the end of chunk 10, fed chunk by chunk at the live
    chunk length. → (index of the first sample above onset_at, [(chunk index, DIN 4150-3 ALARM)])."""
    def run_for(d):
        i = np.arange(int(2 * fs / f_hz))
        b = amp * np.sin(2 * np.pi * f_hz * i / fs)
        start = 10 * n + n - 1 - d - int(np.argmax(b > onset_at))
        v = 1e-5 * np.random.default_rng(seed).standard_normal(30 * n)
        v[start:start + b.size] += b
        return int(np.argmax(np.abs(v) > onset_at)), din3_alarms_by_chunk(v, fs, n)
    return run_for


@pytest.mark.parametrize("f_hz", [4.0, 8.0])
def test_an_exceedance_late_in_a_chunk_alarms_from_that_chunk(f_hz):
    """Below 10 Hz the line 2 foundation value is 5 mm/s. An 8 mm/s sine whose first sample above
    it is one of a chunk's last 12 (the peak, and the zero crossing after it, only in the next
    chunk) alarms from that chunk: the rising flank's sine gives the frequency (the quarter period
    from the crossing to the chunk's end would give 12–19 Hz, a limit above the samples)."""
    run_for = sine_onset_run(f_hz, 8e-3, 5e-3)
    for d in range(12):
        first, alarms = run_for(d)
        assert len(alarms) == 1, d
        k, a = alarms[0]
        assert k == first // 102, (d, k, first)
        assert a.t_s == pytest.approx(100.0 + first / 2048.0, abs=1e-9)
        assert a.limit == pytest.approx(5e-3) and a.frequency_hz == pytest.approx(f_hz, rel=0.1)


@pytest.mark.parametrize("f_hz", [12.0, 20.0, 30.0, 45.0])
def test_no_early_alarm_below_the_frequency_dependent_value(f_hz):
    """Above 10 Hz the value rises with the frequency. Whatever sample of the rising flank a chunk
    ends on, a sine at 0.94 of its own frequency's value never alarms, and one at 1.06 alarms once,
    judged at the sine's frequency (the DIN 4150-3 table, not the estimate, is the yardstick)."""
    lim = line2_foundation_m_s(f_hz)
    quarter = int(2048.0 / f_hz / 4)
    for ratio in (0.94, 1.06):
        run_for = sine_onset_run(f_hz, ratio * lim, 0.8 * 5e-3)       # chunk ends from the warning level on
        for d in range(0, quarter, 2):
            alarms = [a for _, a in run_for(d)[1]]
            if ratio < 1:
                assert alarms == [], (ratio, d, [(a.value, a.limit, a.frequency_hz) for a in alarms])
            else:
                assert len(alarms) == 1, d
                assert alarms[0].frequency_hz == pytest.approx(f_hz, rel=0.05)


def test_no_early_alarm_for_a_triangle_whose_flank_is_straight():
    """A 20 Hz triangle wave (zero-crossing frequency 20 Hz: 7.5 mm/s) at 0.7 of that value, 5.25
    mm/s, chunk ends at every sample of its rising flanks: never an ALARM (a straight flank fits a
    sine of any low frequency, whose value, 5 mm/s, is below the samples)."""
    from scipy import signal as sps
    fs, n = 2048.0, 102
    t = np.arange(int(5 / 20.0 * fs)) / fs
    tri = 0.7 * 7.5e-3 * sps.sawtooth(2 * np.pi * 20.0 * t + np.pi / 2, 0.5)
    for d in range(0, 26, 2):
        v = 1e-5 * np.random.default_rng(d).standard_normal(30 * n)
        v[10 * n + d:10 * n + d + tri.size] += tri
        alarms = [a for _, a in din3_alarms_by_chunk(v, fs, n)]
        assert alarms == [], (d, [(x.value, x.limit, x.frequency_hz) for x in alarms])


@pytest.mark.parametrize("ratio", [0.97, 1.03])
def test_a_peak_whose_half_cycle_ends_in_the_next_chunk_is_judged_with_all_of_it(ratio):
    """A damped 25 Hz oscillation from rest, v = A·exp(-ζωt)·sin(ω_d t), ζ = 0.1: its half cycles
    last π/ω_d exactly (f_d = 24.87 Hz, line 2 foundation value 8.72 mm/s) and its first peak comes
    at atan(ω_d/(ζω))/ω_d = 9.4 ms, before the quarter period (10.1 ms), so the quarter period
    from the start says 26.6 Hz (9.15 mm/s). With the peak in a chunk's last 22 samples, its half
    cycle ends in the next chunk: judged there with all of it, 1.03 of the value alarms once
    (stamped at the first sample above it, at f_d) and 0.97 never."""
    fs, n = 2048.0, 102
    w, zeta = 2 * np.pi * 25.0, 0.1
    wd = w * math.sqrt(1 - zeta ** 2)
    t_p = math.atan(wd / (zeta * w)) / wd
    lim = line2_foundation_m_s(wd / (2 * np.pi))
    amp = ratio * lim / (math.exp(-zeta * w * t_p) * math.sin(wd * t_p))
    for d in range(0, 22, 3):
        t0 = round((10 * n + n - 1 - d) / fs * fs - t_p * fs) / fs   # the peak at ≈ sample n-1-d of chunk 10,
        # the start on a sample (a start from rest between two samples is a kink, which sampling blurs by up to one)
        t = np.arange(80 * n) / fs - t0                  # 4 s: the CLEAR comes 2 s (hold_s) after
        v = np.where(t >= 0, amp * np.exp(-zeta * w * t) * np.sin(wd * t), 0.0)
        v += 1e-6 * np.random.default_rng(d).standard_normal(v.size)
        events = [a for _, a in din3_alarms_by_chunk(v, fs, n, severities=(WARNING, ALARM, CLEAR))]
        alarms = [a for a in events if a.severity == ALARM]
        clear = [a for a in events if a.severity == CLEAR]
        # the CLEAR reports the episode's peak at the frequency of its whole half cycle
        assert len(clear) == 1 and clear[0].frequency_hz == pytest.approx(wd / (2 * np.pi), rel=0.01), d
        if ratio < 1:
            assert alarms == [], (d, [(x.value, x.limit, x.frequency_hz) for x in alarms])
            continue
        assert len(alarms) == 1, d
        a = alarms[0]
        assert a.frequency_hz == pytest.approx(wd / (2 * np.pi), rel=0.01) and a.limit == pytest.approx(lim, rel=0.01)
        assert a.t_s == pytest.approx(100.0 + int(np.argmax(np.abs(v) > a.limit)) / fs, abs=1e-9)


def test_episode_hysteresis_literal():
    e = Episode(warning_fraction=0.8, clear_fraction=0.7, hold_s=2.0)
    ev = []
    for k, val in enumerate([0.5, 0.85, 1.2, 0.9, 0.5, 0.5, 0.5, 0.5, 0.5, 0.5]):  # 1 s steps, limit 1
        ev += e.update(k, k + 1, val, 1.0, 10.0)
    assert [x.severity for x in ev] == [WARNING, ALARM, CLEAR]
    assert ev[-1].t_s == 6 and ev[-1].value == 1.2


def test_offline_block_processing_equals_chunk_by_chunk():
    """process_many with emit_metrics=False (the offline path) gives exactly the alarms and passages
    of feeding the same interleaved multi-sensor stream chunk by chunk, gaps and NaN chunks included."""
    rng = np.random.default_rng(4150)
    fs, n = 1024.0, 51
    streams = {}
    for k, (sid, at, amp, f) in enumerate([("a", 6.0, 8e-3, 8.0), ("b", 7.5, 3e-3, 20.0), ("c", 20.0, 9e-3, 12.0)]):
        t, v = burst(fs, 30.0, amp, f_hz=f, at_s=at, seed=k)
        streams[sid] = np.vstack([v, 0.5 * v + 1e-5 * rng.standard_normal(v.size), 1e-5 * rng.standard_normal(v.size)])
    chunks = []
    for i in range(0, int(30 * fs) - n, n):
        for sid, v in streams.items():
            seq = i // n
            if sid == "b" and seq == 200:
                continue                      # a lost chunk
            samples = v[:, i:i + n].copy()
            if sid == "c" and seq == 300:
                samples[1, 7] = np.nan        # a NaN chunk
            chunks.append(ChunkIn(sid, 50.0 + i / fs, fs, ["x", "y", "z"], samples, seq))
    live = Comparator(emit_metrics=False)
    one = [live.process(c) for c in chunks]
    a1 = [a for x in one for a in x[0]]
    p1 = [p for x in one for p in x[2]]
    batch = Comparator(emit_metrics=False)
    a2, _, p2 = batch.process_many(chunks)
    assert len(a1) > 5 and len(p1) == 2
    assert [(a.severity, a.sensor_id, a.axis, a.t_s, a.value, a.passage_id) for a in a1] == \
        [(a.severity, a.sensor_id, a.axis, a.t_s, a.value, a.passage_id) for a in a2]
    assert [(p.passage_id, p.t_start_s, p.t_end_s, p.sensors, p.speed_method, p.speed_note) for p in p1] == \
        [(p.passage_id, p.t_start_s, p.t_end_s, p.sensors, p.speed_method, p.speed_note) for p in p2]
    for sid in streams:
        r1, r2 = live.sensors[sid].meter.results(), batch.sensors[sid].meter.results()
        for ax in "xyz":
            assert (r1[ax].ppv_m_s, r1[ax].kb_fmax, r1[ax].vdb_max) == (r2[ax].ppv_m_s, r2[ax].kb_fmax, r2[ax].vdb_max)
    assert live.stats["b"].lost_chunks == batch.stats["b"].lost_chunks == 1
    assert live.stats["c"].invalid_chunks == batch.stats["c"].invalid_chunks == 1


# ------------------------------------------------------------------------------------------------ speed
def t2006_passage(fs, v_m_s, seed=1, pre_s=4.0, post_s=6.0, amp=2e-3):
    """A T2006 (axles 0, 1.70, 7.52, 9.22, 15.04, 16.74 m, config/vehicles/t2006.yaml) over a defect:
    each axle's impact at pre_s + x/V a decaying 22 Hz burst (ringing ~0.15 s) of ``amp`` [m/s] peak,
    on noise 1 % of it; returns (v [m/s], the impact times [s])."""
    x = np.array([0.0, 1.70, 7.52, 9.22, 15.04, 16.74])
    n = int((pre_s + x[-1] / v_m_s + post_s) * fs)
    t = np.arange(n) / fs
    tau = pre_s + x / v_m_s
    v = 0.01 * amp * np.random.default_rng(seed).standard_normal(n)
    for tj in tau:
        u = t - tj
        v += np.where(u >= 0, amp * np.sin(2 * np.pi * 22.0 * u) * np.exp(-u / 0.05), 0.0)
    return v, tau


def test_passage_carries_speed_and_vehicle_from_the_axle_spacing():
    v_true = 40 / 3.6
    v, tau = t2006_passage(FS, v_true)
    c, _, _, passages = run(v)
    (p,) = passages
    assert p.vehicle == "t2006" and p.speed_method == "axle_spacing" and p.speed_note == ""
    assert p.speed_m_s == pytest.approx(v_true, rel=0.01)
    assert 0 < p.speed_uncertainty_m_s < 0.01 * v_true and 0.9 < p.vehicle_score <= 1.0
    d = p.speed_dict()
    assert d["speed_kmh"] == pytest.approx(40.0, rel=0.01) and d["start_s"] == p.t_start_s
    assert set(d) >= {"start_s", "end_s", "vehicle", "vehicle_score", "speed_kmh", "speed_uncertainty_kmh",
                      "speed_method"}
    # the buffer is bounded: nothing is kept once the passage is closed, and while idle only the pre-roll
    ss = c.sensors["geo1"]
    assert ss.capture is None and ss.pre_n <= (c.s.pre_roll_s + 0.05) * FS


def test_passage_without_a_matching_vehicle_or_speed_estimate_says_so():
    v, _ = t2006_passage(FS, 40 / 3.6)
    _, _, _, (p,) = run(v, settings=ComparatorSettings(vehicles=("am96",)))
    assert p.vehicle == "" and p.speed_method == "nominal" and "no vehicle matched" in p.speed_note
    assert math.isnan(p.speed_m_s) and math.isnan(p.speed_uncertainty_m_s)
    _, _, _, (q,) = run(v, settings=ComparatorSettings(vehicles=()))       # no estimate asked for
    assert q.speed_method == "unknown" and q.vehicle == "" and math.isnan(q.speed_m_s)


def test_single_burst_passage_gets_the_nominal_speed():
    from railvib.monitoring.axle_speed import SpeedSettings
    t, v = burst(FS, 20.0, 2e-3, f_hz=10.0, at_s=8.0)
    _, _, _, (p,) = run(v, settings=ComparatorSettings(speed=SpeedSettings(nominal_speed_m_s=30 / 3.6)))
    assert p.speed_method == "nominal" and p.vehicle == "" and p.speed_note
    assert p.speed_m_s == pytest.approx(30 / 3.6) and math.isnan(p.speed_uncertainty_m_s)


def test_passage_longer_than_the_buffer_is_not_estimated():
    v, _ = t2006_passage(FS, 40 / 3.6)
    c, _, _, (p,) = run(v, settings=ComparatorSettings(max_passage_s=1.0))
    assert p.speed_method == "nominal" and "longer than the 1 s buffered" in p.speed_note
    assert all(ss.capture is None for ss in c.sensors.values())


def test_two_sensors_with_gaps_and_delays_offline_equals_live():
    """Two sensors (the second 40 ms later, a lost chunk in the passage) chunk by chunk and as one
    offline batch: the same passage, speed and vehicle."""
    fs, n = 1024.0, 51
    v1, _ = t2006_passage(fs, 55 / 3.6, seed=2)
    v2 = np.roll(t2006_passage(fs, 55 / 3.6, seed=3, amp=1e-3)[0], int(0.04 * fs))
    chunks = []
    for i in range(0, v1.size - n, n):
        seq = i // n
        chunks.append(ChunkIn("a", 10.0 + i / fs, fs, ["z"], v1[None, i:i + n], seq))
        if seq != 100:
            chunks.append(ChunkIn("b", 10.0 + i / fs, fs, ["z"], v2[None, i:i + n], seq))
    live = Comparator(emit_metrics=False)
    p1 = [p for c in chunks for p in live.process(c)[2]]
    p2 = Comparator(emit_metrics=False).process_many(chunks)[2]
    assert len(p1) == len(p2) == 1
    key = lambda p: (p.passage_id, p.t_start_s, p.t_end_s, p.vehicle, p.speed_method, p.speed_m_s)  # noqa: E731
    assert key(p1[0]) == key(p2[0])
    assert p1[0].vehicle == "t2006" and p1[0].speed_m_s == pytest.approx(55 / 3.6, rel=0.01)


def test_bad_vehicle_id_is_a_config_error():
    from railvib.config import ConfigError
    with pytest.raises(ConfigError, match="no vehicle 'tram9'"):
        Comparator(ComparatorSettings(vehicles=("tram9",)))


def test_passage_not_seen_from_its_start_or_with_lost_samples_is_not_estimated():
    """A sensor whose stream begins 0.2 s before the first impact (no pre-roll: the head may be
    missing), or that lost a chunk during the passage: no speed from it, and the note says why."""
    v, tau = t2006_passage(FS, 40 / 3.6)
    late = v[int((tau[0] - 0.2) * FS):]
    _, _, _, (p,) = run(late)
    assert p.speed_method == "nominal" and "not seen from its start" in p.speed_note and p.vehicle == ""
    c = Comparator()
    n = 51
    out = []
    for k, i in enumerate(range(0, v.size, n)):
        if k == int(tau[2] * FS) // n:
            continue                                   # lost on the way, in the middle of the train
        out += c.process(ChunkIn("geo1", 1000.0 + i / FS, FS, ["z"], v[None, i:i + n], k))[2]
    (q,) = out
    assert q.speed_method == "nominal" and "samples missing" in q.speed_note


def _full_record(c: Comparator, passages, alarms):
    """Everything a comparator produced and holds: alarms, passages (their DIN 45672-2 and VdB),
    per-sensor stats, meter results and the state left for the next chunks."""
    from dataclasses import asdict
    # episodes are numbered in the order they open, which offline is sensor by sensor within a batch:
    # compared as the same partition of the alarms into episodes
    ids: dict = {}
    rows = [dict(asdict(a), episode_id=ids.setdefault(a.episode_id, len(ids))) for a in alarms]
    out = {"alarms": rows, "passages": [p.speed_dict() for p in passages],
           "stats": {k: asdict(v) for k, v in c.stats.items()}, "periods": [p.as_dict() for p in c.take_periods()]}
    for sid, ss in c.sensors.items():
        res = ss.meter.results()
        out[sid] = ([(res[a].ppv_m_s, res[a].kb_fmax, res[a].vdb_max) for a in ss.axes],
                    ss.pre_n, [t for t, _ in ss.pre], ss.recent_n, ss.active, ss.period,
                    np.concatenate(ss.recent, axis=1).tolist() if ss.recent else [])
    return out


@pytest.mark.parametrize("period_mode", ["fixed", "clock"])
def test_offline_path_passes_quiet_stretches_and_equals_chunk_by_chunk(period_mode):
    """Offline, quiet stretches of a sensor at rest are passed over in bulk, clean runs are counted
    at once: the outputs and the state left (pre-roll, frequency history, stats) equal chunk by
    chunk's — across a DIN 4150-2 period change (06:00 UTC), a driver restart with a contiguous
    clock, a sample-rate change, a lost chunk, a NaN chunk, a duplicate, episodes with a minimum
    duration and passages with their DIN 4150-2/45672-2 values."""
    from railvib.monitoring.alarm_rules import AlarmRule
    fs, n = 1024.0, 51
    t_start = 22 * 3600.0 - 31.0           # 21:59:29 UTC: the night begins in the quiet after the passages
    rng = np.random.default_rng(45672)
    bursts = {"a": [(4.0, 9e-3, 8.0), (25.0, 4e-3, 30.0)], "b": [(5.0, 2e-3, 15.0), (26.0, 1.2e-2, 9.0)]}
    streams = {}
    for sid, bs in bursts.items():
        v = 1e-5 * rng.standard_normal((3, int(36 * fs)))
        for at, amp, f in bs:
            v += np.array([[1.0], [0.4], [0.7]]) * burst(fs, 36.0, amp, f_hz=f, at_s=at, width_s=0.6, noise_m_s=0)[1]
        streams[sid] = v
    chunks = []
    for k, i in enumerate(range(0, int(36 * fs) - n, n)):
        for sid, v in streams.items():
            run_id, seq = (1, k) if sid == "a" or k < 300 else (2, k - 300)   # b's driver restarts, clock contiguous
            if sid == "a" and k == 150:
                continue                                                     # lost
            x = v[:, i:i + n].copy()
            if sid == "b" and k == 420:
                x[2, 3] = np.nan                                             # invalid
            chunks.append(ChunkIn(sid, t_start + i / fs, fs, ["x", "y", "z"], x, seq, run_id=run_id))
            if sid == "a" and k == 500:
                chunks.append(chunks[-1])                                    # a duplicate
    # a third sensor whose rate changes half way
    v = burst(512.0, 36.0, 6e-3, f_hz=12.0, at_s=12.0, width_s=0.5, seed=3)[1]
    for k, i in enumerate(range(0, int(18 * 512), 25)):
        chunks.append(ChunkIn("c", t_start + i / 512.0, 512.0, ["z"], v[None, i:i + 25], k))
    for k, i in enumerate(range(0, int(18 * 1024) - 51, 51)):
        chunks.append(ChunkIn("c", t_start + 18.0 + i / 1024.0, 1024.0, ["z"], 0.5 * v[None, k % 200:k % 200 + 51],
                              10_000 + k))
    settings = ComparatorSettings(evaluation=EvaluationSettings(period="day"), period_mode=period_mode,
                                  alarm=AlarmRule((0.5, 0.8, 1.0), min_duration_s=0.1), pre_roll_s=1.5)
    one = Comparator(settings, emit_metrics=False)
    res = [one.process(c) for c in chunks]
    a1, p1 = [a for r in res for a in r[0]], [p for r in res for p in r[2]]
    a1.sort(key=lambda a: (a.t_s, a.sensor_id, a.axis, a.standard))
    bulk = Comparator(settings, emit_metrics=False)
    a2, p2 = [], []
    for b in range(0, len(chunks), 700):              # batches split runs, as analyze's do
        a, _m, p = bulk.process_many(chunks[b:b + 700])
        a2 += a
        p2 += p
    a2.sort(key=lambda a: (a.t_s, a.sensor_id, a.axis, a.standard))
    assert len(p1) >= 3 and {a.standard for a in a1} == {"DIN 4150-3", "DIN 4150-2"}
    assert one.stats["a"].duplicates == 1 and one.stats["a"].lost_chunks == 1 and one.stats["b"].restarts == 1
    assert one.stats["c"].rate_changes == 1 and one.stats["b"].invalid_chunks == 1
    assert period_mode == "fixed" or {s.period for s in one.sensors.values()} == {"night"}
    assert _full_record(one, p1, a1) == _full_record(bulk, p2, a2)


def test_chunk_columns_give_what_a_list_of_chunks_gives():
    """process_many over ChunkColumns (a bag's batch as columns, ChunkIn made only when needed)
    equals process_many over the same chunks as a list."""
    from railvib.monitoring.comparator import ChunkColumns
    fs, n = 1024.0, 51
    rng = np.random.default_rng(7)
    chunks = []
    v = {s: 1e-5 * rng.standard_normal((3, int(20 * fs))) + burst(fs, 20.0, 9e-3, f_hz=8.0, at_s=at, seed=k)[1]
         for k, (s, at) in enumerate((("a", 6.0), ("b", 6.5)))}
    for k, i in enumerate(range(0, int(20 * fs) - n, n)):
        for s, x in v.items():
            if not (s == "b" and k == 77):
                chunks.append(ChunkIn(s, 100.0 + i / fs, fs, ["x", "y", "z"], x[:, i:i + n].copy(), k, run_id=3))
    cols = ChunkColumns(**{f: [getattr(c, f) if f != "axes" else tuple(c.axes) for c in chunks]
                           for f in ChunkColumns.FIELDS})
    r1 = Comparator(emit_metrics=False).process_many(chunks)
    r2 = Comparator(emit_metrics=False).process_many(cols)
    assert len(r1[0]) > 2 and len(r1[2]) == 1
    assert _full_record(Comparator(), r1[2], r1[0])["alarms"] == _full_record(Comparator(), r2[2], r2[0])["alarms"]
    assert [p.speed_dict() for p in r1[2]] == [p.speed_dict() for p in r2[2]]
    with pytest.raises(ValueError, match="missing columns"):
        ChunkColumns(sensor_id=["a"])
