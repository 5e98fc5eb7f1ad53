"""What a vibration monitor logs: DIN 4150-2 day/night periods over days, thresholds of the period
in force, interval records, the preview content, event snapshots with pre-trigger."""
import datetime as dt
import math

import numpy as np
import pytest

from railvib.evaluation import EvaluationSettings
from railvib.monitoring.comparator import ChunkIn, Comparator, ComparatorSettings
from railvib.monitoring.episodes import WARNING
from railvib.standards import fta

BERLIN = "Europe/Berlin"


def kb_of_sine(amp_m_s, f_hz):
    """KB_Fmax of a steady sine [m/s] by the analogue chain: weighting 1/sqrt(1 + (5.6/f)²), 2-pole
    Butterworth 0.8 Hz high-pass and 100 Hz low-pass, and the 2f ripple of the running mean square
    (τ = 0.125 s): KB_F² peaks at (B²/2)(1 + 1/sqrt(1 + (4πfτ)²)), v in mm/s."""
    b = amp_m_s * 1e3 / math.sqrt(1 + (5.6 / f_hz) ** 2) / math.sqrt(1 + (0.8 / f_hz) ** 4) \
        / math.sqrt(1 + (f_hz / 100.0) ** 4)
    return b / math.sqrt(2) * math.sqrt(1 + 1 / math.sqrt(1 + (4 * math.pi * f_hz * 0.125) ** 2))


def utc(y, m, d, h, mi=0, tz=BERLIN):
    from zoneinfo import ZoneInfo
    return dt.datetime(y, m, d, h, mi, tzinfo=ZoneInfo(tz)).timestamp()


def test_a_26_hour_record_gives_every_day_and_night_verdict():
    """From 04:00 local (Berlin, summer time) for 26.5 h at 256 Hz: 100 cycles of trains (a 16 Hz sine,
    KB_FTi = K ≈ 0.3) in the day of June 1 and 100 at its night. Residential, surface tram (1999:
    A_u ×1.5, A_r ×1.5): KB_FTr = K·sqrt(100·30 s / T_r) — by day 0.068 ≤ A_r 0.105 (met), by night
    0.097 > A_r 0.075 (not met); the 2 h of the first night and the quiet cycles count as 0."""
    from railvib.analyze import analyze_chunks
    fs, chunk_s = 256.0, 10.0
    f, amp = 16.0, 0.3 / kb_of_sine(1.0, 16.0)
    k = kb_of_sine(amp, f)
    t0 = utc(2026, 6, 1, 4)
    day_train, night_train = utc(2026, 6, 1, 10), utc(2026, 6, 1, 23)
    n = int(chunk_s * fs)
    tt = np.arange(n) / fs

    def chunks():
        for i in range(int(26.5 * 3600 / chunk_s)):
            t = t0 + i * chunk_s
            on = any(s <= t < s + 100 * 30.0 for s in (day_train, night_train))
            v = (amp * np.sin(2 * np.pi * f * (tt + i * chunk_s)) if on else np.zeros(n))[None, :]
            yield ChunkIn("g", t, fs, ["z"], v, i)
    cs = ComparatorSettings(evaluation=EvaluationSettings(area="residential", source="surface_tram"),
                            time_zone=BERLIN, vehicles=(), din45672_2=False)
    rep = analyze_chunks(chunks(), cs.evaluation, "26h", comp_settings=cs)
    per = {(p["period"], p["date"]): p for p in rep["periods"]}
    assert list(per) == [("night", "2026-05-31"), ("day", "2026-06-01"), ("night", "2026-06-01"),
                         ("day", "2026-06-02")]
    first, day, night, last = per.values()
    assert first["complete"] and first["coverage"] == pytest.approx(2 / 8)
    assert first["axes"]["z"]["kb_ftr"] == 0.0 and first["axes"]["z"]["verdict"] == "met"
    assert day["complete"] and day["coverage"] == pytest.approx(1.0)
    assert day["axes"]["z"]["kb_fmax"] == pytest.approx(k, rel=0.02)
    assert day["axes"]["z"]["kb_ftr"] == pytest.approx(k * math.sqrt(100 * 30 / (16 * 3600)), rel=0.02)
    assert day["axes"]["z"]["kb_ftm"] == pytest.approx(k * math.sqrt(100 / 1920), rel=0.02)
    assert day["axes"]["z"]["verdict"] == "met" and day["overall"] == "met"
    assert night["complete"] and night["axes"]["z"]["kb_ftr"] == pytest.approx(k * math.sqrt(100 * 30 / (8 * 3600)),
                                                                              rel=0.02)
    assert night["axes"]["z"]["verdict"] == "not met" and "night" in night["class"]
    assert not last["complete"] and last["coverage"] == pytest.approx(0.5 / 16)
    assert dt.datetime.fromtimestamp(day["start_s"], dt.timezone.utc).hour == 4   # 06:00 CEST


def test_clock_period_judges_night_passages_by_night_limits():
    """The same burst (KB ≈ 0.19: above the night A_u 0.15, below the day A_u 0.225 of a surface tram in
    a residential area) at 12:00 and at 23:30 local time: only the night one warns."""
    fs = 512.0
    f, amp = 16.0, 0.19 / kb_of_sine(1.0, 16.0)
    cs = ComparatorSettings(period_mode="clock", time_zone=BERLIN, vehicles=(), din45672_2=False)
    c = Comparator(cs, emit_metrics=False)
    n = int(0.05 * fs)
    t = np.arange(int(30 * fs)) / fs
    v = amp * np.sin(2 * np.pi * f * t) * ((t > 10) & (t < 14))
    alarms = []
    for start in (utc(2026, 6, 1, 12), utc(2026, 6, 1, 23, 30)):
        for j, i in enumerate(range(0, t.size, n)):
            alarms += c.process(ChunkIn("g", start + i / fs, fs, ["z"], v[None, i:i + n], j + int(start)))[0]
    warn = [a for a in alarms if a.standard == "DIN 4150-2" and a.severity == WARNING]
    assert len(warn) == 1 and warn[0].t_s > utc(2026, 6, 1, 23) and "night" in warn[0].clause
    assert warn[0].limit == pytest.approx(0.15)


def test_interval_records_hold_the_maxima_of_each_interval():
    """interval_s 5 with 1 s metrics over 20 s: four records. A 25 Hz sine of amplitude A in 6–9 s,
    sampled at 1 kHz on its peaks: PPV = A, frequency 25 Hz, KB_Fmax of the steady sine, VdB of a
    whole 1 s window inside the burst 20 lg((A/√2)/2.54e-8 m/s); the other records are silent."""
    fs, a_m_s = 1000.0, 2e-3
    cs = ComparatorSettings(interval_s=5.0, vehicles=(), din45672_2=False)
    c = Comparator(cs)
    t = np.arange(int(20 * fs)) / fs
    v = a_m_s * np.sin(2 * np.pi * 25.0 * t) * ((t >= 6) & (t < 9))
    previews = []
    for j, i in enumerate(range(0, t.size, 50)):
        c.process(ChunkIn("g", i / fs, fs, ["z"], v[None, i:i + 50], j))
        previews += c.take_previews()
    recs = c.take_intervals()
    assert [(r.t_start_s, r.t_end_s) for r in recs] == [(0, 5), (5, 10), (10, 15), (15, 20)]
    ax = recs[1].axes[0]
    assert ax["ppv"] == pytest.approx(a_m_s, rel=1e-6)
    assert ax["dominant_frequency"] == pytest.approx(25.0, rel=1e-3)
    assert ax["kb_fmax"] == pytest.approx(kb_of_sine(a_m_s, 25.0), rel=0.01)
    assert ax["vdb"] == pytest.approx(20 * math.log10(a_m_s / math.sqrt(2) / 2.54e-8), abs=0.05)
    assert recs[0].axes[0]["ppv"] == 0.0 and recs[2].axes[0]["ppv"] < 1e-9
    assert recs[3].axes[0]["vdb_max"] == pytest.approx(ax["vdb"], abs=1e-9)   # the record's largest so far
    # the preview: one per chunk, peak |v| of the chunk, its last sample
    assert len(previews) == 400
    sid, t_end, interval, peak, last, kb = previews[130]        # samples 6500..6549
    assert (sid, t_end, interval) == ("g", pytest.approx(6.55), pytest.approx(0.05))
    assert peak[0] == pytest.approx(np.max(np.abs(v[6500:6550]))) and last[0] == v[6549]


def test_fta_reference_is_one_micro_inch_per_second():
    assert fta.vdb(2.54e-8) == pytest.approx(0.0, abs=1e-9)


def _chunk_msg(sid, axes, fs, t0, seq, x):
    from railvib_msgs.msg import VibrationChunk
    from nodes.ros_util import to_stamp
    m = VibrationChunk()
    m.header.stamp, m.header.frame_id = to_stamp(t0), "foundation"
    m.sensor_id, m.axes, m.sample_rate, m.sequence, m.run_id = sid, list(axes), fs, seq, 7
    m.quantity, m.unit = "velocity", "m/s"
    m.samples_per_axis = x.shape[1]
    m.samples = x.astype(np.float32).ravel().tolist()
    return m


def test_event_snapshot_holds_exactly_the_pre_and_post_window(tmp_path):
    """Two sensors (1 kHz in 50-sample chunks, 2 axes; 200 Hz in 10-sample chunks) from t = 100 s; a
    trigger at 110.0123 s with 2 s before and 3 s after: the window [108.0123, 113.0123) holds the
    samples from 108.013 to 113.012 s (5000 per axis) and from 108.015 to 113.010 s (1000). The bag
    opens in the mcap library and in rosbags, and its samples are those streamed (sample value = its
    index, so every sample is accounted for)."""
    from mcap_ros2.reader import read_ros2_messages
    from rosbags.rosbag2 import Reader
    from rosbags.typesys import Stores, get_typestore, get_types_from_msg
    from nodes.comparator import snapshot_items
    from railvib.io.msg_schema import message_definition_text
    from railvib.monitoring.snapshots import Snapshotter, write_snapshot
    snap = Snapshotter(2.0, 3.0)
    done = []
    sensors = {"/railvib/sensors/a": ("a", ("x", "z"), 1000.0, 50), "/railvib/sensors/b": ("b", ("z",), 200.0, 10)}
    for k in range(int(20 * 20)):              # 50 ms steps, both sensors
        t = 100.0 + k * 0.05
        if k == 201:
            snap.trigger(110.0123, "alarm")
        for topic, (sid, axes, fs, n) in sensors.items():
            for j in range(int(round(0.05 * fs)) // n):
                t0 = t + j * n / fs
                i0 = int(round((t0 - 100.0) * fs))
                x = np.vstack([np.arange(i0, i0 + n) + 1e6 * a for a in range(len(axes))]).astype(float)
                done += snap.add(topic, t0, fs, n, _chunk_msg(sid, axes, fs, t0, i0 // n, x))
    assert len(done) == 1 and done[0].complete and (done[0].start_s, done[0].end_s) == (108.0123, 113.0123)
    bag = write_snapshot(tmp_path / "snap", snapshot_items(done[0]), {t: "railvib_msgs/msg/VibrationChunk"
                                                                       for t in sensors}, {})
    got = {}
    for f in sorted(bag.glob("*.mcap")):
        for rm in read_ros2_messages(str(f)):
            m = rm.ros_msg
            got.setdefault(rm.channel.topic, []).append(
                (m.header.stamp.sec + m.header.stamp.nanosec * 1e-9, np.asarray(m.samples).reshape(len(m.axes), -1),
                 m.sample_rate))
    for topic, first, last, count in (("/railvib/sensors/a", 108.013, 113.012, 5000),
                                      ("/railvib/sensors/b", 108.015, 113.010, 1000)):
        x = np.concatenate([s for _t, s, _f in got[topic]], axis=1)
        fs = got[topic][0][2]
        assert x.shape[1] == count
        assert got[topic][0][0] == pytest.approx(first, abs=1e-7)
        t_last = got[topic][-1][0] + (got[topic][-1][1].shape[1] - 1) / fs
        assert t_last == pytest.approx(last, abs=1e-7)
        i_first = int(round((first - 100.0) * fs))
        assert np.array_equal(x[0], np.arange(i_first, i_first + count))     # no sample lost or repeated
    ts = get_typestore(Stores.ROS2_JAZZY)
    ts.register(get_types_from_msg(message_definition_text("railvib_msgs/msg/VibrationChunk"),
                                   "railvib_msgs/msg/VibrationChunk"))
    n_rosbags = {}
    with Reader(bag) as r:
        for c, _t, raw in r.messages():
            m = ts.deserialize_cdr(raw, c.msgtype)
            n_rosbags[c.topic] = n_rosbags.get(c.topic, 0) + int(m.samples_per_axis)
    assert n_rosbags == {"/railvib/sensors/a": 5000, "/railvib/sensors/b": 1000}


def test_overlapping_triggers_extend_one_snapshot_and_bad_windows_are_refused():
    from railvib.monitoring.snapshots import Snapshotter, window_slice
    s = Snapshotter(1.0, 2.0)
    s.trigger(10.0, "passage p1")
    s.trigger(11.5, "alarm")
    assert len(s.pending) == 1 and s.pending[0].end_s == 13.5 and s.pending[0].reasons == ["passage p1", "alarm"]
    assert window_slice(10.0, 100.0, 50, 10.105, 10.2) == (11, 20)
    for pre, post in ((-1.0, 2.0), (1.0, 601.0), (0.0, 0.0), (math.nan, 1.0)):
        with pytest.raises(ValueError, match="snapshot"):
            Snapshotter(pre, post)


def test_analyze_json_has_din45672_2_per_passage_and_the_class_averages(tmp_path, capsys):
    import json
    from railvib.cli.analyze import main
    from tests.helpers.records import write_csv
    fs = 2048.0
    t = np.arange(int(20 * fs)) / fs
    v = 2e-3 * np.sin(2 * np.pi * 40.0 * t) * ((t >= 7) & (t < 13))
    path = write_csv(tmp_path / "r.csv", t, {"geo_z": v})
    assert main([str(path), "--json", "--vehicles", "none"]) == 0
    rep = json.loads(capsys.readouterr().out)
    (p,) = rep["passages"]
    d = p["din45672_2"]["geo/z"]
    assert d["evaluated"] and d["v_e_m_s"] == pytest.approx(2e-3 / math.sqrt(2) * math.sqrt(6 / 3600), rel=0.02)
    cls = rep["din45672_2_classes"]["unidentified"]["geo/z"]
    assert cls["passages"] == 1 and cls["v_e_m_s"] == pytest.approx(d["v_e_m_s"])
    assert main([str(path), "--vehicles", "none"]) == 0
    out = capsys.readouterr().out
    assert "DIN 45672-2 geo/z: T1 4.00 s" in out and "L_vE" in out and "energy average unidentified" in out


@pytest.mark.parametrize("args, message", [
    (["--time-zone", "Mars/Olympus"], "--time-zone: time zone 'Mars/Olympus': not a known IANA time zone"),
    (["--indicative-kb"], "--indicative-kb: applies with --allow-low-rate")])
def test_analyze_bad_options_exit_2_with_one_line(tmp_path, capsys, args, message):
    from railvib.cli.analyze import main
    from tests.helpers.records import write_csv
    path = write_csv(tmp_path / "r.csv", np.arange(4096) / 1024.0, {"z": np.zeros(4096)})
    assert main([str(path), *args]) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1, err


def test_analyze_low_rate_with_an_indicative_kb(tmp_path, capsys):
    """100 Hz: --allow-low-rate --indicative-kb gives KB_Fmax, marked indicative in the JSON and the table."""
    import json
    from railvib.cli.analyze import main
    from tests.helpers.records import write_csv
    fs = 100.0
    t = np.arange(int(30 * fs)) / fs
    v = 1e-3 * np.sin(2 * np.pi * 5.0 * t)
    path = write_csv(tmp_path / "r.csv", t, {"z": v})
    assert main([str(path), "--json", "--allow-low-rate", "--indicative-kb"]) == 0
    rep = json.loads(capsys.readouterr().out)
    c = rep["channels"]["z"]
    ripple = 1 + 1 / math.sqrt(1 + (4 * math.pi * 5.0 * 0.125) ** 2)
    assert c["kb_fmax"] == pytest.approx(1 / math.sqrt(2) / math.sqrt(1 + (5.6 / 5) ** 2) * math.sqrt(ripple), rel=0.02)
    assert any("indicative (fs < 200 Hz)" in n for n in c["din4150_2"]["notes"])
    assert any("indicative (fs < 200 Hz)" in w for w in rep["warnings"])
    assert main([str(path), "--allow-low-rate", "--indicative-kb"]) == 0
    assert "indicative (fs < 200 Hz)" in capsys.readouterr().out


def test_preview_joins_short_chunks_to_stay_at_or_below_60_hz():
    """10 ms chunks (100 Hz): previews every 2 chunks (20 ms, 50 Hz), peak over both, last sample of the second."""
    fs = 1000.0
    c = Comparator(ComparatorSettings(vehicles=(), din45672_2=False))
    v = np.sin(np.arange(2000) * 0.37)[None, :] * 1e-4
    pv = []
    for k in range(200):
        c.process(ChunkIn("g", k * 0.01, fs, ["z"], v[:, k * 10:(k + 1) * 10], k))
        pv += c.take_previews()
    assert len(pv) == 100
    _sid, t_end, interval, peak, last, _kb = pv[7]
    assert t_end == pytest.approx(0.16) and interval == pytest.approx(0.02)
    assert peak[0] == pytest.approx(np.max(np.abs(v[0, 140:160]))) and last[0] == v[0, 159]


def test_a_table_verdict_that_differs_from_its_period_line_says_why():
    """Issue 23 item 12: the table's DIN 4150-2 verdict takes the record for the whole period, the period
    line judges the period's cycles so far; where the two differ for a receiver, one note says why
    (and only there)."""
    from railvib.analyze import verdict_differences
    from railvib.evaluation import EvaluationSettings
    channels = {"edge/z": {"din4150_2": {"verdict": "not met", "kb_ftr": 1.555}},
                "far/z": {"din4150_2": {"verdict": "met", "kb_ftr": 0.1}}}
    periods = [{"period": "day", "date": "2026-12-25", "sensor_id": "edge", "coverage": 0.004, "complete": False,
                "axes": {"z": {"verdict": "met", "kb_ftr": 0.035}}},
               {"period": "day", "date": "2026-12-25", "sensor_id": "far", "coverage": 0.004, "complete": False,
                "axes": {"z": {"verdict": "met", "kb_ftr": 0.004}}},
               {"period": "night", "date": "2026-12-25", "sensor_id": "edge", "coverage": 0.0, "complete": False,
                "axes": {"z": {"verdict": "not met", "kb_ftr": 0.2}}}]
    (note,) = verdict_differences(channels, periods, EvaluationSettings(period="day"))
    assert note.startswith("edge/z: DIN 4150-2 'not met' in the table, 'met' in the day line of 2026-12-25")
    assert "KB_FTr 1.555 from the record's cycles repeated over the whole reference period" in note
    assert "KB_FTr 0.035 from the period's cycles so far (coverage 0%, not ended)" in note
    assert verdict_differences(channels, periods[1:2], EvaluationSettings(period="day")) == []
    two = verdict_differences(channels, periods, EvaluationSettings(period="day", trains_per_hour=6, cycles="passage"))
    assert "from 6 trains per hour" in two[0]
