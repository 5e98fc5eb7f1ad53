"""Speed and vehicle from the axle-impact train (railvib.monitoring.axle_speed): synthetic impact
trains, the physics' forces through a ground response, bad input, and passages of the simulated
world (railvib.world) through the comparator core, against the world's ground truth."""
import dataclasses
import math

import numpy as np
import pytest
from scipy import signal

from railvib.config import ConfigError
from railvib.monitoring import axle_speed as ax
from railvib.monitoring.axle_speed import SensorSegment, SpeedSettings, estimate_speed, load_layout, load_layouts

# axle positions behind the leading axle [m], read off config/vehicles/*.yaml (wheelsets' x_m)
T2006_X = [0.0, 1.70, 7.52, 9.22, 15.04, 16.74]
AM96_X = [0.0, 2.56, 18.70, 21.26, 26.70, 29.26, 45.10, 47.66, 53.10, 55.66, 71.80, 74.36]
AXLES = {"t2006": T2006_X, "am96": AM96_X}
LIBRARY = load_layouts(["t2006", "am96"])


def burst_kernel(rng, fs, n_modes=3):
    """A ground-filtered impact: decaying 15–40 Hz modes ringing 0.1–0.3 s, unit peak."""
    t = np.arange(int(0.6 * fs)) / fs
    k = np.zeros_like(t)
    for _ in range(n_modes):
        f, ring = rng.uniform(15, 40), rng.uniform(0.1, 0.3)
        k += rng.uniform(0.5, 1.0) * np.sin(2 * np.pi * f * t + rng.uniform(0, 2 * np.pi)) * np.exp(-3 * t / ring)
    k *= 1 - np.exp(-t / 0.004)
    return k / np.abs(k).max()


def impact_train(vehicle, v_m_s, rng, fs=1024.0, n_sensors=2, snr=8.0, pre_s=1.0, post_s=2.5, amp_spread=0.25,
                 x_m=None):
    """Segments of n_sensors sensors: every axle of ``vehicle`` hits a defect at pre_s + x_j / V
    (plus a delay per sensor up to 60 ms), each impact ±amp_spread in amplitude, convolved with the
    sensor's own burst, a quasi-static bump per axle (1–3 Hz), and red noise at ``snr`` (r.m.s. of the
    impacts over that of the noise)."""
    x = np.asarray(AXLES[vehicle] if x_m is None else x_m)
    n = int((pre_s + x[-1] / v_m_s + 0.6 + post_s) * fs)
    t = np.arange(n) / fs
    amps = 1 + amp_spread * rng.standard_normal(x.size)
    segs = []
    for s in range(n_sensors):
        delay = rng.uniform(0.0, 0.06)
        p = np.zeros(n)
        np.add.at(p, np.round((pre_s + delay + x / v_m_s) * fs).astype(int), amps)
        y = 1e-4 * np.convolve(p, burst_kernel(rng, fs))[:n]
        for tx in pre_s + delay + x / v_m_s:
            y += 3e-5 * np.exp(-((t - tx) / 0.3) ** 2)
        on = (t > pre_s) & (t < pre_s + x[-1] / v_m_s + 0.3)
        noise = signal.lfilter([1.0], [1.0, -0.9], rng.standard_normal(n))
        noise *= np.sqrt(np.mean(y[on] ** 2)) / snr / noise.std()
        segs.append(SensorSegment(f"s{s}", 100.0, fs, (y + noise)[None, :]))
    return segs


def ground(force_n, fs, modes):
    """Velocity [m/s] of a modal ground Σ a s / (s² + 2ζωs + ω²) for a force [N] (bilinear)."""
    v = np.zeros_like(force_n)
    for f0, zeta, a in modes:
        w = 2 * np.pi * f0
        b, d = signal.bilinear([a, 0.0], [1.0, 2 * zeta * w, w * w], fs)
        v += signal.lfilter(b, d, force_n)
    return v


# ------------------------------------------------------------------------------------------------
def test_layouts_are_the_vehicle_files_axles():
    lay = {x.vehicle_id: x for x in LIBRARY}
    assert lay["t2006"].x_m == pytest.approx(T2006_X) and lay["am96"].x_m == pytest.approx(AM96_X)
    assert {x.vehicle_id for x in load_layouts()} >= {"t2006", "am96"}   # default: all of config/vehicles


def test_speed_and_vehicle_of_synthetic_impact_trains():
    """T2006 at 20–80 km/h, AM96 at 60–140 km/h, two sensors each with its own ground and delay:
    speed within 3 % (the truth is what made the record), the right vehicle, and the stated
    uncertainty covering the error."""
    rng = np.random.default_rng(2026)
    errs, within_3_sigma = [], 0
    for vehicle, lo, hi in (("t2006", 20, 80), ("am96", 60, 140)):
        for _ in range(8):
            v = rng.uniform(lo, hi) / 3.6
            e = estimate_speed(impact_train(vehicle, v, rng), LIBRARY)
            assert e.speed_method == "axle_spacing", e.note
            assert e.vehicle == vehicle, (vehicle, v * 3.6, e.candidates)
            err = (e.speed_m_s - v) / v
            assert abs(err) <= 0.03, (vehicle, v * 3.6, e.speed_m_s * 3.6)
            assert 0 < e.speed_uncertainty_m_s < 0.05 * v and 0.7 <= e.vehicle_score <= 1.0
            errs.append(abs(err))
            within_3_sigma += abs(e.speed_m_s - v) <= 3 * e.speed_uncertainty_m_s
    assert np.median(errs) < 0.005
    assert within_3_sigma >= 0.9 * len(errs)


def test_one_noisy_sensor_never_gives_a_confident_wrong_number():
    """One sensor at SNR 3: what is reported as measured is the right vehicle within 3 σ of the truth;
    what is too uncertain says so (method nominal) — and most passages still get a speed."""
    rng = np.random.default_rng(103)
    measured = 0
    for vehicle, lo, hi in (("t2006", 20, 80), ("am96", 60, 140)):
        for _ in range(8):
            v = rng.uniform(lo, hi) / 3.6
            e = estimate_speed(impact_train(vehicle, v, rng, n_sensors=1, snr=3.0), LIBRARY)
            if e.speed_method == "nominal":
                assert e.note and math.isnan(e.speed_uncertainty_m_s)
                continue
            measured += 1
            assert e.vehicle == vehicle and abs(e.speed_m_s - v) <= 3 * e.speed_uncertainty_m_s, (vehicle, v * 3.6, e)
    assert measured >= 10


@pytest.mark.parametrize("vehicle, v_kmh", [("t2006", 30.0), ("am96", 100.0)])
def test_physics_forces_through_a_modal_ground(vehicle, v_kmh):
    """railvib.physics forces (a pulse joint) summed over the wheelsets, through a 22 Hz / 12 Hz
    modal ground and a building-like 18 Hz mode at the second sensor, with sensor noise."""
    from railvib.physics import Defect, simulate_passage
    res = simulate_passage(vehicle, "ballasted", Defect("pulse", 1e-3, 5e-3), v_kmh / 3.6)
    fs = 1024.0
    sos = signal.butter(8, 400.0, fs=res.sample_rate_hz, output="sos")      # anti-alias, then sample at fs
    f_dyn = signal.sosfiltfilt(sos, (res.force_n - res.static_wheel_load_n[:, None]).sum(axis=0))
    dyn = np.interp(np.arange(0.0, res.time_s[-1], 1 / fs), res.time_s, f_dyn)
    force = np.concatenate([np.zeros(int(fs)), dyn, np.zeros(int(2 * fs))])
    rng = np.random.default_rng(3)
    v1 = ground(force, fs, [(22.0, 0.12, 7e-5), (12.0, 0.2, 2.3e-5)])
    v2 = ground(force, fs, [(18.0, 0.05, 0.9e-5), (22.0, 0.12, 0.6e-5)])
    segs = [SensorSegment("found", 0.0, fs, (v1 + 3e-5 * rng.standard_normal(v1.size))[None, :]),
            SensorSegment("top", 0.0, fs, (v2 + 1e-5 * rng.standard_normal(v2.size))[None, :])]
    e = estimate_speed(segs, LIBRARY)
    assert e.vehicle == vehicle and e.speed_method == "axle_spacing"
    assert e.speed_m_s * 3.6 == pytest.approx(v_kmh, rel=0.01)
    # the first impact at 1 s + the simulation's lead-in (the time the leading wheelset reaches the defect)
    assert e.first_impact_s == pytest.approx(1.0 + res.impact_time_s[0], abs=0.06)


# ------------------------------------------------------------------------------------------------ the search's parts
def test_templates_are_the_impact_train_convolved_with_the_burst():
    """Each template row: an impulse per axle at x_j / V (split linearly between its two samples)
    convolved with the burst g (np.convolve), zero after its stated length."""
    rng = np.random.default_rng(7)
    g, rate = rng.random(23), 100.0
    speeds = np.array([3.1, 7.77, 12.5, 40.0])
    T = ax._Templates(AM96_X, speeds, g, rate)
    for row, v in zip(T.m, speeds):
        imp = np.zeros(T.m.shape[1] + 2)
        for x in AM96_X:
            k = x / v * rate
            imp[int(k)] += 1 - (k - int(k))
            imp[int(k) + 1] += k - int(k)
        want = np.convolve(imp, g)[: T.m.shape[1]]
        assert row == pytest.approx(want, abs=1e-12)
        assert T.lengths[list(speeds).index(v)] >= np.flatnonzero(want)[-1] + 1
    assert T.sum == pytest.approx(T.m.sum(axis=1)) and T.sum2 == pytest.approx((T.m ** 2).sum(axis=1))


def test_correlation_search_equals_a_direct_pearson_scan():
    """_correlate against np.corrcoef of the envelope with the template placed at every allowed t0
    (zero elsewhere): the best discrete placement, refined by the parabola through its neighbours;
    templates longer than the envelope and empty windows give −inf; with and without windows."""
    rng = np.random.default_rng(8)
    rate = 100.0
    g = ax._kernel(0.07, 0.01, rate)
    e = np.abs(signal.lfilter([1.0], [1.0, -0.8], rng.standard_normal(537)))
    speeds = np.geomspace(2.0, 40.0, 40)                     # the slow T2006s do not fit in 5.37 s
    T = ax._Templates(T2006_X, speeds, g, rate)
    lo = rng.uniform(0, 300, speeds.size)
    hi = lo + rng.uniform(-5, 60, speeds.size)               # some windows empty
    for window in (False, True):
        r, t0 = ax._correlate(e, T, lo, hi, first=30) if window else ax._correlate(e, T, first=30)
        for i in range(speeds.size):
            n_len = T.lengths[i]
            ks = [k for k in range(e.size) if k >= 30 and k + n_len <= e.size
                  and (not window or lo[i] <= k <= hi[i])]
            if not ks:
                assert r[i] == -np.inf and math.isnan(t0[i])
                continue
            def pearson(k):
                z = np.zeros(e.size)
                z[k:k + T.m.shape[1]] = T.m[i, : e.size - k]
                return np.corrcoef(z, e)[0, 1]
            rs = np.array([pearson(k) for k in ks])
            j = int(np.argmax(rs))
            if 0 < j < len(ks) - 1 and rs[j - 1] - 2 * rs[j] + rs[j + 1] < 0:
                a, b, c = rs[j - 1], rs[j], rs[j + 1]
                d = 0.5 * (a - c) / (a - 2 * b + c)
                want_r, want_t = b - 0.25 * (a - c) * d, ks[j] + d
            else:
                want_r, want_t = rs[j], ks[j]
            assert r[i] == pytest.approx(want_r, abs=1e-9) and t0[i] == pytest.approx(want_t, abs=1e-6), (window, i)


def test_axle_bases_are_the_closed_form_bumps():
    """The adaptive fit's basis at each axle: (1 − e^(−u/rise)) e^(−u/decay), u = t − τ_j − onset ≥ 0,
    up to t − τ_j = 0.8 s, for every onset × rise × decay, zero elsewhere (also for impacts
    before the record and after its end)."""
    rate, n = 100.0, 400
    tau = np.array([-0.5, 0.011, 1.234, 3.8, 4.5])
    B = ax._axle_bases(n, tau, rate)
    t = np.arange(n) / rate
    k = 0
    for o in ax._ONSETS_S:
        for rise in ax._RISES_S:
            for decay in ax._DECAYS_S:
                for j, tj in enumerate(tau):
                    u = t - tj - o
                    on = (u >= 0) & (t - tj <= ax._G_END_S)
                    want = np.where(on, (1 - np.exp(-np.where(on, u, 0) / rise)) * np.exp(-np.where(on, u, 0) / decay),
                                    0.0)
                    assert B[j, k] == pytest.approx(want, abs=1e-15), (o, rise, decay, tj)
                k += 1
    assert B.shape == (tau.size, k, n)


# ------------------------------------------------------------------------------------------------ bad input
def test_vehicle_not_in_the_library_is_not_matched():
    """An AM96 against a library of the T2006 only (and the reverse): "no vehicle matched",
    method nominal, no speed — not the T2006 at a third of the speed."""
    rng = np.random.default_rng(11)
    for vehicle, other, v_kmh in (("am96", "t2006", 90.0), ("am96", "t2006", 130.0), ("t2006", "am96", 40.0),
                                  ("t2006", "am96", 70.0)):
        e = estimate_speed(impact_train(vehicle, v_kmh / 3.6, rng), load_layouts([other]))
        assert e.vehicle == "" and e.speed_method == "nominal" and ax.NO_VEHICLE in e.note, (vehicle, e.note)
        assert math.isnan(e.speed_m_s) and math.isnan(e.speed_uncertainty_m_s)


def test_an_unknown_layout_is_not_matched():
    """A four-axle vehicle that is neither (axles 0, 2.0, 12.0, 14.0 m) at 50 km/h."""
    rng = np.random.default_rng(5)
    e = estimate_speed(impact_train("t2006", 50 / 3.6, rng, x_m=[0.0, 2.0, 12.0, 14.0]), LIBRARY)
    assert e.vehicle == "" and e.speed_method == "nominal" and ax.NO_VEHICLE in e.note


def test_too_few_impacts_gives_nominal_with_the_configured_speed():
    rng = np.random.default_rng(1)
    s = SpeedSettings(nominal_speed_m_s=30 / 3.6)
    one = impact_train("t2006", 30 / 3.6, rng, x_m=[0.0])       # a single impact (e.g. a drop test)
    e = estimate_speed(one, LIBRARY, s)
    assert e.speed_method == "nominal" and "too few impacts" in e.note
    assert e.speed_m_s == pytest.approx(30 / 3.6) and math.isnan(e.speed_uncertainty_m_s) and e.vehicle == ""


@pytest.mark.parametrize("case", ["noise", "nan", "low_rate", "short", "empty"])
def test_unusable_segments_say_so(case):
    rng = np.random.default_rng(2)
    fs = 1024.0
    x = {"noise": 1e-5 * rng.standard_normal((1, 8192)), "nan": np.full((1, 8192), np.nan),
         "low_rate": 1e-3 * rng.standard_normal((1, 400)), "short": 1e-3 * rng.standard_normal((1, 300)),
         "empty": np.zeros((1, 0))}[case]
    e = estimate_speed([SensorSegment("g", 0.0, 50.0 if case == "low_rate" else fs, x)], LIBRARY)
    assert e.speed_method == "nominal" and e.note and math.isnan(e.speed_m_s) and e.vehicle == ""


def test_speed_outside_the_search_range_is_not_reported_as_measured():
    """A T2006 at 8 km/h with the search from 10 km/h: no confident number."""
    rng = np.random.default_rng(4)
    v = 8 / 3.6
    e = estimate_speed(impact_train("t2006", v, rng), LIBRARY, SpeedSettings(v_min_m_s=10 / 3.6))
    assert e.speed_method == "nominal" or abs(e.speed_m_s - v) <= 0.03 * v, e


def test_a_train_cut_at_its_head_is_never_a_confident_wrong_number():
    """Records that begin anywhere from before the first impact to the middle of the train (a sensor
    that started late): either the right vehicle and speed within 3 σ, or nominal with a note."""
    rng = np.random.default_rng(21)
    measured = 0
    for vehicle, v_kmh in (("t2006", 70.0), ("am96", 110.0)):
        v = v_kmh / 3.6
        segs = impact_train(vehicle, v, rng)
        fs = segs[0].fs_hz
        for cut in np.arange(0.0, 1.0 + AXLES[vehicle][-1] / v, 0.1):
            cs = [SensorSegment(g.sensor_id, g.t0_s + cut, fs, g.samples[:, int(cut * fs):]) for g in segs]
            e = estimate_speed(cs, LIBRARY)
            if e.speed_method == "axle_spacing":
                measured += 1
                assert e.vehicle == vehicle and abs(e.speed_m_s - v) <= 3 * e.speed_uncertainty_m_s, (vehicle, cut, e)
            else:
                assert e.note and math.isnan(e.speed_m_s)
    assert measured >= 10        # with a quiet lead of 0.3 s or more the train is measured


def test_bad_layouts_are_config_errors(tmp_path):
    with pytest.raises(ConfigError, match="no vehicle 'no_such_tram'.*|am96, t2006"):
        load_layout("no_such_tram")
    one = tmp_path / "one.yaml"
    one.write_text("name: X\nwheelsets:\n  - {name: ws1, x_m: 0.0, mass_kg: 900}\n")
    with pytest.raises(ConfigError, match="at least two wheelsets"):
        load_layout(one)
    assert estimate_speed(impact_train("t2006", 10.0, np.random.default_rng(0)), []).note == \
        "no vehicle layouts to match"


# ------------------------------------------------------------------------------------------------ the world
def _world_available():
    try:
        import railvib.world  # noqa: F401
        from railvib.world import World, load_world, resolve_world_path  # noqa: F401
        return True
    except ImportError:
        return False


world_only = pytest.mark.skipif(not _world_available(), reason="railvib.world (the simulated world) is not there")


def world_passages(seed, duration_s, speed_kmh=(20.0, 80.0), vehicles=("t2006", "am96"), interval_s=(30.0, 38.0),
                   libraries=(("t2006", "am96"),), **world_changes):
    """The world of config/worlds/tram_line_seed.yaml (its ground, noise, geophones, ADC, payloads,
    irregular track) with the T2006 and the AM96 at random speeds, read as the sensor driver would
    (ADC codes → velocity, 0.05 s chunks per sensor) through the comparator core, one comparator per
    vehicle library; ``world_changes`` replace WorldConfig fields (e.g. more noise). Returns
    (detected passages of the first library, the world's passage truth), or with several libraries
    ({library: detected passages}, truth)."""
    from railvib.monitoring.comparator import ChunkIn, Comparator, ComparatorSettings
    from railvib.world import World, load_world, resolve_world_path
    from railvib.world.config import VehicleMix
    cfg = load_world(resolve_world_path("tram_line_seed"))
    mix = tuple(VehicleMix(v, 1.0, (0.0, 8000.0 if v == "t2006" else 20000.0)) for v in vehicles)
    cfg = dataclasses.replace(cfg, vehicles=mix, speed_m_s=(speed_kmh[0] / 3.6, speed_kmh[1] / 3.6),
                              interval_s=interval_s, **world_changes)
    w = World(cfg, seed)
    scale = w.adc.lsb_v / cfg.sensitivity_v_per_m_s     # counts → m/s (the geophone's 4.5 Hz is not corrected)
    rows = {}
    for i, c in enumerate(w.channels):
        sid, axis = c.split("/")
        rows.setdefault(sid, []).append((i, axis))
    # the speed and vehicle only: no DIN 45672-2 values of the passages (tests/test_din45672_2.py has them)
    comps = {lib: Comparator(ComparatorSettings(vehicles=tuple(lib), din45672_2=False), emit_metrics=False)
             for lib in libraries}
    n = int(round(0.05 * w.fs_hz))
    out = {lib: [] for lib in libraries}
    for k in range(int(duration_s / 0.05)):
        blk = w.read(n)
        chunks = [ChunkIn(sid, blk.t0_s, w.fs_hz, [a for _, a in r], blk.counts[[i for i, _ in r]] * scale, k)
                  for sid, r in rows.items()]
        for lib, comp in comps.items():
            out[lib] += comp.process_many(chunks)[2]
    truth = [r for r in w.truth if r["kind"] == "passage" and r["window_s"][1] < blk.t0_s - 3.0]
    return (out[libraries[0]] if len(libraries) == 1 else out), truth


def _match(passages, truth):
    """The detected passage holding each true passage's first impact."""
    return [(t, next((p for p in passages if p.t_start_s - 1.0 <= t["impact_times_s"][0] <= p.t_end_s), None))
            for t in truth]


@world_only
def test_world_passages_speed_within_3_percent_and_the_right_vehicle():
    """Done-when of issue 10 item 2: ≥ 20 world passages (T2006 and AM96, 20–80 km/h, payloads,
    noise, geophones, fixed seeds): every passage detected, speed within 3 % of the truth, the right
    vehicle for ≥ 95 %. And with a library that lacks the passing vehicle: "no vehicle matched",
    method nominal — never the other vehicle at a wrong speed."""
    both, only_t, only_a = ("t2006", "am96"), ("t2006",), ("am96",)
    pairs, alone = [], []
    for seed in (1, 2, 3):
        out, truth = world_passages(seed, 300.0, libraries=(both, only_t, only_a))
        pairs += _match(out[both], truth)
        alone += [(t, p, lib[0]) for lib in (only_t, only_a) for t, p in _match(out[lib], truth)]
    assert len(pairs) >= 20
    speeds = [t["speed_kmh"] for t, _ in pairs]
    assert min(speeds) < 35 and max(speeds) > 65          # the range is covered
    assert all(p is not None for _, p in pairs), [t["t_impact_s"] for t, p in pairs if p is None]
    right = sum(p.vehicle == t["vehicle"] for t, p in pairs)
    assert right >= 0.95 * len(pairs), [(t["vehicle"], t["speed_kmh"], p.vehicle, p.speed_note) for t, p in pairs]
    for t, p in pairs:
        assert p.speed_method == "axle_spacing", (t["vehicle"], t["speed_kmh"], p.speed_note)
        assert p.speed_m_s == pytest.approx(t["speed_m_s"], rel=0.03), (t["vehicle"], t["speed_kmh"], p.speed_m_s * 3.6)
        assert p.speed_uncertainty_m_s < 0.03 * p.speed_m_s
    others = [(t, p) for t, p, lib in alone if t["vehicle"] != lib]
    assert len(others) >= 20
    for t, p in others:
        assert p.vehicle == "" and p.speed_method == "nominal" and ax.NO_VEHICLE in p.speed_note, \
            (t["vehicle"], t["speed_kmh"], p.vehicle, p.speed_m_s * 3.6)


# ------------------------------------------------------------------------------------------------ the node
def test_comparator_node_publishes_speed_and_vehicle(ros_env, tmp_path):
    """A T2006 at 40 km/h replayed through a sensor_driver into the comparator node (vehicles and
    nominal speed as parameters): the PassageEvent carries the measured speed, its uncertainty, the
    method, the vehicle and its score, and validates against msgs_json/."""
    import json
    import pathlib

    import jsonschema

    from tests.conftest import start, stop
    from tests.helpers.waits import echo_to_file
    from tests.helpers.records import sensors_yaml, write_csv
    fs, v_true = 1024.0, 40 / 3.6
    rng = np.random.default_rng(12)
    (seg,) = impact_train("t2006", v_true, rng, fs=fs, n_sensors=1, snr=20.0, pre_s=8.0, post_s=4.5)
    z = seg.samples[0] * (1.5e-3 / np.abs(seg.samples[0]).max())       # 1.5 mm/s peak: a passage
    rec = write_csv(tmp_path / "rec.csv", np.arange(z.size) / fs, {"z": z})
    sens = sensors_yaml(tmp_path / "s.yaml", rec, sensor_id="geo1", pace="realtime")
    diag, seen = echo_to_file(ros_env, tmp_path / "diag.jsonl", "/diagnostics")
    comp = start(["-m", "nodes.comparator", "--ros-args", "-p", "vehicles:=['t2006', 'am96']",
                  "-p", "nominal_speed_kmh:=25.0"], ros_env)
    echo = start(["-m", "nodes.echo", "/railvib/passages", "--timeout", "90", "--count", "1"], ros_env)
    seen.wait_status("railvib comparator", alive=(comp,))   # up: it subscribes within 1 s of the topic appearing
    drv = start(["-m", "nodes.sensor_driver", "--ros-args", "-p", f"sensors_file:={sens}"], ros_env)
    try:
        out, _ = echo.communicate(timeout=120)
    finally:
        stop(drv)
        c_out, c_err = stop(comp)
        stop(diag)
    recs = [json.loads(x) for x in out.splitlines() if x.strip()]
    assert recs, c_err[-2000:]
    m = recs[0]["msg"]
    assert m["vehicle"] == "t2006" and m["speed_method"] == "axle_spacing" and m["speed_source"] == "axle_spacing"
    assert m["speed"] == pytest.approx(v_true, rel=0.02) and 0 < m["speed_uncertainty"] < 0.02 * v_true
    assert 0.7 <= m["vehicle_score"] <= 1.0 and m["speed_note"] == ""
    schema = json.loads((pathlib.Path(__file__).resolve().parents[1] / "msgs_json" /
                         "railvib_msgs.PassageEvent.schema.json").read_text())
    jsonschema.validate(m, schema)
