"""The simulated world (railvib.world) against closed forms and independent estimates.

Every expected value is derived here from the world file's inputs, not read from the code: wave
speeds from c_s and ν (Viktorov), Boussinesq's static displacement, the geophone's response at its
corner, the ADC step, the configured noise level, the drop-weight hits' truth.
"""
import math
import pathlib

import numpy as np
import pytest
import yaml
from scipy import signal

from railvib.config import ConfigError
from railvib.world import Adc, Geophone, World, load_world, run_drop_test
from railvib.world.traffic import Passage

ROOT = pathlib.Path(__file__).resolve().parents[1]
WORLD = ROOT / "config" / "worlds" / "tram_line_seed.yaml"


def world_file(tmp_path, name="w.yaml", **changes):
    """The shipped world file with top-level sections updated (dotted keys: ``ground.layer_thickness_m``)."""
    d = yaml.safe_load(WORLD.read_text())
    for key, value in changes.items():
        node, *path = key.split(".")
        target = d
        for p in [node] + path[:-1]:
            target = target.setdefault(p, {})
        if path:
            target[path[-1]] = value
        else:
            d[node] = value
    p = tmp_path / name
    p.write_text(yaml.safe_dump(d, sort_keys=False))
    return p


@pytest.fixture(scope="module")
def world():
    return World(WORLD, seed=1)


@pytest.fixture(scope="module")
def passage_40(world):
    """A T2006 with 4 t of passengers at 40 km/h, its first wheelset at the defect 10 s after the start."""
    return Passage(0, 10.0, "t2006", 4000.0, 40 / 3.6)


def rayleigh_speed(cs, nu):
    """Viktorov's approximation of the Rayleigh-wave speed [m/s]."""
    return cs * (0.862 + 1.14 * nu) / (1 + nu)


# ---------------------------------------------------------------------------- determinism
def test_same_seed_same_samples_however_read(tmp_path):
    path = world_file(tmp_path, **{"traffic.first_passage_s": 3.0, "traffic.speed_kmh": [50.0, 60.0]})
    a, b = World(path, seed=7), World(path, seed=7)
    x = np.concatenate([a.read(n).counts for n in (1000, 3000, 2000, 2192)], axis=1)   # 8 s
    y = np.concatenate([b.read(333).counts for _ in range(24)] + [b.read(8192 - 24 * 333).counts], axis=1)
    assert x.shape == y.shape == (8, 8192)
    assert np.array_equal(x, y)
    assert np.abs(x).max() > 1000          # the passage is in it
    c = World(path, seed=8).read(1024).counts
    assert not np.array_equal(c, x[:, :1024])


# ---------------------------------------------------------------------------- propagation
def test_delay_between_receivers_is_delta_r_over_rayleigh_speed(world, passage_40):
    """track_edge (y = 3 m) and far_field (y = 15 m) lie on one line through the defect: every rail
    seat at the defect is 12 m farther from the second. Cross-correlation of the passage's vertical
    velocities (10–100 Hz, 16× interpolated) gives the delay; tolerance 1.5 ms (1.7 %): the rail seats
    spread ±2 m along the track (Δr down to 11.8 m) and the near-field term shifts the phase slightly."""
    cfg = yaml.safe_load(WORLD.read_text())["ground"]
    expected = 12.0 / rayleigh_speed(cfg["shear_wave_speed_m_s"], cfg["poisson_ratio"])
    r = world.passage_response(passage_40)
    sos = signal.butter(4, [10, 100], "bandpass", fs=world.fs_hz, output="sos")
    a = signal.resample_poly(signal.sosfiltfilt(sos, r.v_m_s[world.channels.index("track_edge/z")]), 16, 1)
    b = signal.resample_poly(signal.sosfiltfilt(sos, r.v_m_s[world.channels.index("far_field/z")]), 16, 1)
    cc = signal.correlate(b, a, mode="full", method="fft")
    delay = signal.correlation_lags(b.size, a.size)[np.argmax(cc)] / (16 * world.fs_hz)
    print(f"delay {delay * 1e3:.2f} ms, Δr/c_R {expected * 1e3:.2f} ms")
    assert delay == pytest.approx(expected, abs=1.5e-3)


def test_moving_static_load_gives_the_boussinesq_bowl_and_the_point_model_nothing(tmp_path):
    """A constant 60 kN (30 kN per rail) moving at V past a receiver y = 8 m from the track: the
    quasi-static surface displacement is Boussinesq's u_z = −P(1 − ν)/(2πG r(t)), r² = (Vt)² + y², so
    v_z(t) = P(1 − ν)V² t/(2πG r³), peak 0.385·P(1 − ν)V/(2πG y²) at t = ±y/(V√2). Compared below 3 Hz
    (the bowl is at V/y ≈ 0.7 Hz; the rail seats add a sleeper-passing ripple at V/d = 7.9 Hz).
    The predictor's model (all F − F_static at the defect) gives exactly zero for it."""
    path = world_file(tmp_path, receivers=[{"id": "r", "x_m": 0.0, "y_m": 8.0, "location": "ground", "axes": ["z"]}],
                      **{"ground.source_half_length_m": 120.0, "ground.entry_taper_m": 30.0})
    w = World(path, seed=1)
    g = yaml.safe_load(path.read_text())["ground"]
    G, nu = g["density_kg_m3"] * g["shear_wave_speed_m_s"] ** 2, g["poisson_ratio"]
    P, V, y, L = 60e3, 20 / 3.6, 8.0, 120.0
    n = int(2 * L / V * w.fs_hz)
    t = np.arange(n) / w.fs_hz - L / V             # t = 0: the load abreast of the receiver
    x = (V * t)[None, :]
    load = np.full((1, n), P / 2)
    v = w.loads_response({0: (load, x), 1: (load, x)})[0, :n]
    v = signal.sosfiltfilt(signal.butter(4, 3.0, fs=w.fs_hz, output="sos"), v)
    closed = P * (1 - nu) / (2 * math.pi * G) * V ** 2 * t / ((V * t) ** 2 + y ** 2) ** 1.5
    win = np.abs(t) <= 3 * y / V
    peak = 0.385 * P * (1 - nu) * V / (2 * math.pi * G * y ** 2)
    assert np.abs(closed[win]).max() == pytest.approx(peak, rel=2e-3)      # the closed form's own peak
    assert np.abs(v[win]).max() == pytest.approx(peak, rel=0.05)
    assert np.sqrt(np.mean((v[win] - closed[win]) ** 2)) < 0.05 * np.sqrt(np.mean(closed[win] ** 2))
    assert v[win][t[win] < 0].min() < 0 < v[win][t[win] > 0].max()       # down while approaching


def test_moving_loads_differ_measurably_from_all_force_at_the_defect(world, passage_40):
    """The same true forces, once where the wheels are (the world) and once all at the defect on
    their own rail (point_two_rails: isolates the moving-load error) or all on the near rail through
    the near rail's mobility (point: what the predictor does with a near-rail drop test). Reported in
    dB of PPV and of the waveform difference; the moving-load error must be measurable (≥ 5 % of
    the r.m.s. somewhere in the building) and the near-rail mobility over-predicts the ground."""
    res = {m: world.passage_response(passage_40, m).v_m_s for m in ("moving", "point_two_rails", "point")}
    rows = []
    for c, ch in enumerate(world.channels):
        mv = res["moving"][c]
        ppv = {m: np.abs(v[c]).max() for m, v in res.items()}
        diff = np.sqrt(np.mean((res["point_two_rails"][c] - mv) ** 2) / np.mean(mv ** 2))
        rows.append((ch, ppv["moving"] * 1e3, 20 * math.log10(ppv["point_two_rails"] / ppv["moving"]),
                     20 * math.log10(ppv["point"] / ppv["moving"]), diff))
        print(f"{ch:14s} PPV {rows[-1][1]:.3f} mm/s; all at the defect, own rail {rows[-1][2]:+.1f} dB, "
              f"near rail {rows[-1][3]:+.1f} dB; waveform difference {diff:.0%} of the r.m.s.")
    building = [r for r in rows if not r[0].startswith(("track_edge", "far_field"))]
    assert max(r[4] for r in building) > 0.05
    ground_z = [r for r in rows if r[0] in ("track_edge/z", "far_field/z")]
    # near-rail mobility × both rails' force: > 3 dB high (the shipped world's footprint_eccentricity 1)
    assert all(r[3] > 3.0 for r in ground_z)


# ---------------------------------------------------------------------------- instrument chain
def _sine_fit(y, t, f):
    """Amplitude and phase [rad] of the f component of y (least squares)."""
    a = np.column_stack([np.sin(2 * np.pi * f * t), np.cos(2 * np.pi * f * t)])
    s, c = np.linalg.lstsq(a, y, rcond=None)[0]
    return math.hypot(s, c), math.atan2(c, s)


def test_geophone_gain_at_its_corner_is_one_over_two_zeta_with_a_90_degree_lead():
    fs, f0, zeta, sens = 1024.0, 4.5, 0.7, 28.8
    t = np.arange(int(40 * fs)) / fs
    keep = t > 20
    out = {}
    for f in (f0, 200.0):
        g = Geophone(fs, 1, f0, zeta, sens)
        y = g(np.sin(2 * np.pi * f * t)[None, :])[0]
        out[f] = _sine_fit(y[keep], t[keep], f)
    u = 200.0 / f0
    hf = u * u / math.hypot(u * u - 1, 2 * zeta * u)        # |H| at 200 Hz, within 3e-4 of 1
    assert out[200.0][0] / sens == pytest.approx(hf, rel=2e-3)
    assert out[f0][0] / out[200.0][0] == pytest.approx(1 / (2 * zeta) / hf, rel=2e-3)
    assert math.degrees(out[f0][1]) == pytest.approx(90.0, abs=0.5)


def test_adc_step_is_full_scale_over_two_to_the_23_and_it_clips_at_full_scale():
    adc = Adc(24, 2.5)
    lsb = 2.5 / 2 ** 23
    v = np.linspace(-3.2e-6, 3.2e-6, 2001)          # ±10.7 steps
    levels = np.unique(adc(v)) * lsb
    assert np.allclose(np.diff(levels), lsb, rtol=1e-12)
    assert np.max(np.abs(adc(v) * lsb - v)) <= lsb / 2 * (1 + 1e-9)
    big = adc(np.array([-7.0, -2.5, 2.5, 7.0]))
    assert list(big) == [-2 ** 23, -2 ** 23, 2 ** 23 - 1, 2 ** 23 - 1]


# ---------------------------------------------------------------------------- levels
def test_passage_ppv_at_seven_metres_in_the_seed_range(world):
    """Seed 001 table 1: 0.13–12.6 mm/s at 2.7–13 m for a T2006 over a 1 mm step at 20–80 km/h."""
    for v_kmh, payload in ((20, 0.0), (60, 8000.0)):
        r = world.passage_response(Passage(0, 10.0, "t2006", payload, v_kmh / 3.6))
        ppv = {c: np.abs(r.v_m_s[i]).max() * 1e3 for i, c in enumerate(world.channels)}
        print(v_kmh, "km/h:", ", ".join(f"{c} {p:.2f}" for c, p in ppv.items()), "mm/s")
        found = max(ppv[f"foundation/{a}"] for a in "xyz")
        assert 0.1 < found < 13.0
        assert all(0.1 < ppv[c] < 13.0 for c in ("track_edge/z", "foundation/z", "far_field/z"))
        assert ppv["track_edge/z"] > ppv["foundation/z"] > ppv["far_field/z"]


# ---------------------------------------------------------------------------- drop-weight test
def test_drop_test_mobility_matches_the_worlds_point_transfer(world, tmp_path):
    """The virtual drop-weight record through the project's mobility estimate: the bad hits the world
    made (one double, one clipped) are the ones rejected, and |M| at the foundation agrees with the
    world's own point transfer from the defect (near rail) within 1.5 dB over 10–80 Hz."""
    from railvib.io.tabular import read_csv
    from railvib.prediction.mobility import estimate_mobility
    res = run_drop_test(world, tmp_path / "drop.csv")
    kinds = [h["kind"] for h in res.hits]
    assert kinds.count("double") == 1 and kinds.count("clipped") == 1
    rec = read_csv(res.path)
    j = rec.channels.index("force")
    names = [c for c in rec.channels if c != "force"]
    mob = estimate_mobility(rec.v_m_s[j], rec.v_m_s[[i for i, c in enumerate(rec.channels) if c != "force"]],
                            rec.fs_hz, names)
    status = [h["status"] for h in mob.hit_log]
    bad = {"double": "double_hit", "clipped": "clipped"}
    assert status == [bad.get(k, "used") for k in kinds]
    f = mob.frequency_hz
    band = (f >= 10) & (f <= 80)
    true = world.point_mobility(f[band], "near")
    for axis in "xyz":
        i = names.index(f"foundation/{axis}")
        err = 20 * np.log10(np.abs(mob.values[i, band]) / np.abs(true[f"foundation/{axis}"]))
        print(f"foundation/{axis}: |M| error over 10–80 Hz: max {np.abs(err).max():.2f} dB, mean {err.mean():+.2f} dB")
        assert np.abs(err).max() < 1.5


# ---------------------------------------------------------------------------- configuration
@pytest.mark.parametrize("changes, field", [
    ({"ground.shear_wave_speed_m_s": None}, "ground.shear_wave_speed_m_s"),
    ({"traffic.speed_kmh": [60.0, 20.0]}, "traffic.speed_kmh"),
    ({"line.defect.type": "crack"}, "line.defect.type"),
    ({"receivers": [{"id": "a", "y_m": 5.0, "axes": ["z", "w"]}]}, "receivers[0].axes[1]"),
    ({"noise.microtremor.rms_m_s": "loud"}, "noise.microtremor.rms_m_s"),
    ({"instrument.adc_bits": 40}, "instrument.adc_bits"),
    ({"ground.typo_m": 1.0}, "ground.typo_m"),
])
def test_world_file_errors_name_file_and_field(tmp_path, changes, field):
    d = yaml.safe_load(WORLD.read_text())
    for key, value in changes.items():
        *path, last = key.split(".")
        target = d
        for p in path:
            target = target[p]
        if value is None:
            del target[last]
        else:
            target[last] = value
    p = tmp_path / "bad.yaml"
    p.write_text(yaml.safe_dump(d))
    with pytest.raises(ConfigError) as exc:
        load_world(p)
    assert exc.value.path == str(p) and exc.value.field == field
    assert str(p) in str(exc.value) and f"'{field}'" in str(exc.value)


def test_record_csv_holds_the_calibrated_samples_and_the_truth_of_its_stretch(tmp_path):
    """World.write_record_csv: read back by the project's CSV reader, the record equals the ADC
    codes times the calibration (volts per count / sensitivity) of a second world with the same seed."""
    import numpy as np
    from railvib.io.tabular import read_csv
    from railvib.world import World, load_world, resolve_world_path
    cfg = load_world(resolve_world_path("tram_line_seed"))
    truth = World(cfg, seed=3).write_record_csv(tmp_path / "r.csv", 12.0, block_s=2.5)
    rec = read_csv(tmp_path / "r.csv")
    ref = World(cfg, seed=3).read(int(12.0 * cfg.sample_rate_hz)).counts * (cfg.volts_per_count / cfg.sensitivity_v_per_m_s)
    assert rec.fs_hz == pytest.approx(cfg.sample_rate_hz, rel=1e-9) and rec.v_m_s.shape == ref.shape
    np.testing.assert_allclose(rec.v_m_s, ref, rtol=1e-6, atol=1e-12)
    assert len(truth) == 1 and truth[0]["kind"] == "passage"   # the first tram reaches the defect at 8 s
