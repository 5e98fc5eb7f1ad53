"""The force resampler (railvib.signal.resample) against analytic signals, and the one prediction
pipeline (railvib.prediction.predict) shared by the simulator node and railvib predict.

References are independent of the code: sines and Gaussian impacts in closed form, and a
single-degree-of-freedom receiver (mass m, spring k, damper c: M(f) = jω / (k − mω² + jωc))
whose time response comes from scipy.signal.lsim."""
import json
import math

import numpy as np
import pytest
from scipy import signal

from railvib.prediction.mobility import Mobility
from railvib.prediction.predict import (ForceRecord, force_record, predict_passage, prediction_band_hz,
                                        read_forces_csv, write_forces_csv)
from railvib.signal.resample import resample

FS_SIM = 25000.0          # the simulator's fine grid (40 µs)
FS_ODD = 27397.260274     # a step of 36.5 µs: no small-integer ratio to 2048 Hz
EDGE_S = 0.05             # margin kept from the record's ends in pointwise comparisons [s]


def sines(t, comps):
    return sum(a * np.sin(2 * np.pi * f * t + ph) for f, a, ph in comps)


# ------------------------------------------------------------------------------ the resampler

@pytest.mark.parametrize("fs_in", [FS_SIM, FS_ODD])
@pytest.mark.parametrize("fs_out", [2048.0, 4096.0])
def test_sines_below_the_new_nyquist_come_through_within_0p1_percent(fs_in, fs_out):
    t = np.arange(int(2.0 * fs_in)) / fs_in
    # up to 0.39 · fs_out: inside the pass band (0.8 × the new Nyquist)
    comps = [(3.7, 500.0, 0.3), (97.0, 20.0, 1.1), (0.21 * fs_out, 5.0, 2.0), (0.39 * fs_out, 1.0, 0.7)]
    x = 30e3 + sines(t, comps)
    to, y = resample(np.vstack([x, x[::-1]]), fs_in, fs_out)
    m = (to > EDGE_S) & (to < t[-1] - EDGE_S)
    # least-squares amplitude of each component at the exact output times t_k = k / fs_out
    basis = [np.ones(m.sum())]
    for f, _a, _ph in comps:
        basis += [np.sin(2 * np.pi * f * to[m]), np.cos(2 * np.pi * f * to[m])]
    coef, *_ = np.linalg.lstsq(np.array(basis).T, y[0, m], rcond=None)
    for i, (f, a, ph) in enumerate(comps):
        amp = math.hypot(coef[1 + 2 * i], coef[2 + 2 * i])
        assert amp == pytest.approx(a, rel=1e-3), f"{f:g} Hz"
        assert math.atan2(coef[2 + 2 * i], coef[1 + 2 * i]) == pytest.approx(ph, abs=1e-3), f"{f:g} Hz"
    # pointwise: the samples sit at k / fs_out (no drift of a rational approximation of the ratio)
    assert np.max(np.abs(y[0, m] - 30e3 - sines(to[m], comps))) < 1e-3 * 1.0
    assert coef[0] == pytest.approx(30e3, rel=1e-9)


@pytest.mark.parametrize("fs_in", [FS_SIM, FS_ODD])
@pytest.mark.parametrize("f_tone", [1030.0, 1300.0, 2000.0, 2050.0, 3500.0, 9000.0])
def test_a_tone_above_the_new_nyquist_is_attenuated_more_than_60_db(fs_in, f_tone):
    fs_out = 2048.0
    t = np.arange(int(2.0 * fs_in)) / fs_in
    to, y = resample(np.cos(2 * np.pi * f_tone * t + 0.4), fs_in, fs_out)
    m = (to > EDGE_S) & (to < t[-1] - EDGE_S)
    assert np.max(np.abs(y[m])) < 1e-3   # > 60 dB (the design gives > 110 dB)


def test_the_output_rate_is_exactly_the_requested_one():
    for fs_in, fs_out, n in [(FS_SIM, 2048.0, 87501), (FS_ODD, 2048.0, 95000), (FS_SIM, 1000.0, 10),
                             (2048.0, 2000.0, 99)]:
        to, y = resample(np.zeros(n), fs_in, fs_out, t0_s=1.5)
        duration = (n - 1) / fs_in
        assert y.size == math.floor(duration * fs_out + 1e-9) + 1      # up to the last input sample
        assert np.array_equal(to, 1.5 + np.arange(y.size) / fs_out)


def gaussian_impacts(t, f0, impacts):
    """F0 + Σ A exp(−((t − t_i)/σ)²); impulse of each: A σ √π."""
    return f0 + sum(a * np.exp(-((t - ti) / s) ** 2) for ti, a, s in impacts)


@pytest.mark.parametrize("fs_in", [FS_SIM, FS_ODD])
def test_mean_and_impulse_are_conserved(fs_in):
    fs_out = 2048.0
    t = np.arange(int(3.0 * fs_in)) / fs_in
    f0 = 29.7e3
    impacts = [(0.98, 106e3, 0.4e-3), (1.184, 90e3, 0.25e-3), (2.5, 60e3, 1e-3)]
    x = gaussian_impacts(t, f0, impacts)
    to, y = resample(x, fs_in, fs_out)
    impulse = sum(a * s * math.sqrt(math.pi) for _ti, a, s in impacts)     # ∫(F − F0) dt, closed form
    assert np.sum(y - f0) / fs_out == pytest.approx(impulse, rel=1e-6)
    total = f0 * y.size / fs_out + impulse                                  # ∫F dt over the output's span
    assert np.sum(y) / fs_out == pytest.approx(total, rel=1e-6)


@pytest.mark.parametrize("fs_in", [FS_SIM, FS_ODD])
def test_static_load_and_impact_do_not_ring_before_it(fs_in):
    """A record that starts at the static load (a step from 0 at t = 0 for a zero-padded filter) and
    carries an impact and a change of level: no ringing at the record's start or end, and none
    earlier than 25 ms before the impact (the filter's reach at 2048 Hz is 19 ms)."""
    fs_out = 2048.0
    t = np.arange(int(1.5 * fs_in)) / fs_in
    f0, t_imp = 29.7e3, 0.5
    x = gaussian_impacts(t, f0, [(t_imp, 100e3, 0.3e-3)]) + 2e3 * (t >= 1.0)    # ends 2 kN higher
    to, y = resample(x, fs_in, fs_out)
    assert np.max(np.abs(y[to < t_imp - 0.025] - f0)) < 1e-9 * f0
    assert np.max(np.abs(y[(to > t_imp + 0.025) & (to < 1.0 - 0.025)] - f0)) < 1e-6 * f0
    assert np.max(np.abs(y[to > 1.0 + 0.025] - f0 - 2e3)) < 1e-9 * f0
    # the impact itself: band-limited (lower peak), at the right place
    assert to[np.argmax(y)] == pytest.approx(t_imp, abs=1 / fs_out)
    assert f0 < y.max() < f0 + 100e3


def test_bad_rates_are_errors():
    for bad in (0.0, -2048.0, math.nan, math.inf, "fast"):
        with pytest.raises(ValueError, match="output sample rate"):
            resample(np.zeros(10), FS_SIM, bad)


# ------------------------------------------------------------------------------ the pipeline

M_KG, F0_HZ, ZETA = 2000.0, 20.0, 0.08
K = M_KG * (2 * np.pi * F0_HZ) ** 2
C = 2 * ZETA * np.sqrt(K * M_KG)


def sdof_mobility(fmax_hz=1024.0, df_hz=0.5, receivers=("geo/z",)):
    f = np.arange(0, fmax_hz + df_hz / 2, df_hz)
    w = 2 * np.pi * np.maximum(f, 1e-9)
    m = 1j * w / (K - M_KG * w ** 2 + 1j * w * C)
    n = len(receivers)
    return Mobility(f, np.tile(m, (n, 1)), np.ones((n, f.size)), list(receivers), 5, 2 * fmax_hz)


def sdof_response(force, fs):
    _, v, _ = signal.lsim(signal.lti([1.0, 0.0], [M_KG, C, K]), force, np.arange(force.size) / fs)
    return v


def test_the_force_the_mobility_multiplies_is_the_dynamic_force_of_both_rails():
    fs = 2048.0
    t = np.arange(int(4 * fs)) / fs
    static = np.array([29.7e3, 28.1e3])
    force = np.array([gaussian_impacts(t, static[0], [(1.0, 50e3, 4e-3)]),
                      gaussian_impacts(t, static[1], [(1.2, 40e3, 4e-3)])])
    rec = ForceRecord(t, force, fs, static, 2, ["ws1", "ws2"])
    tt, v = predict_passage(rec, sdof_mobility(), band_hz=(0.5, 400.0))
    v_ref = sdof_response(2 * (force - static[:, None]).sum(axis=0), fs)
    assert np.array_equal(tt, t)
    assert np.max(np.abs(v[0])) == pytest.approx(np.max(np.abs(v_ref)), rel=0.01)
    assert np.linalg.norm(v[0] - v_ref) / np.linalg.norm(v_ref) < 0.02


def test_the_band_stays_within_the_forces_pass_band():
    fs = 2048.0
    f = np.arange(0, 4000.25, 0.5)                 # coherent up to 4 kHz: beyond the force's Nyquist
    mob = Mobility(f, np.full((1, f.size), 1e-6 + 0j), np.ones((1, f.size)), ["flat"], 5, 8000.0)
    lo, hi = prediction_band_hz(mob, 0, fs, taper_hz=2.0)
    assert lo == 0.0 and hi + 2.0 == pytest.approx(0.4 * fs)     # the taper ends at 0.8 × Nyquist
    # Hann-windowed tone bursts on the static load through a flat 1 µm/s/N: v = 1e-6 · 2 · burst
    # inside the band (700 Hz), nothing above it (950 Hz, below the Nyquist)
    t = np.arange(int(2 * fs)) / fs
    hann = np.sin(np.pi * t / t[-1]) ** 2
    for f_tone, gain in [(700.0, 1.0), (950.0, 0.0)]:
        burst = 1e3 * np.sin(2 * np.pi * f_tone * t) * hann
        rec = ForceRecord(t, 30e3 + burst[None, :], fs, np.array([30e3]), 2, ["ws1"])
        _, v = predict_passage(rec, mob, band_hz=(5.0, 4000.0))
        assert np.max(np.abs(v[0] - gain * 2e-6 * burst)) < 1e-5 * 2e-6 * 1e3, f_tone
    with pytest.raises(ValueError, match="pass band"):
        prediction_band_hz(mob, 0, 200.0, band_hz=(90.0, 400.0))


def test_forces_csv_reads_back_the_same_floats(tmp_path):
    from railvib.io.tabular import read_csv
    fs = 2048.0
    t = np.arange(3000) / fs
    rng = np.random.default_rng(4)
    rec = ForceRecord(t, 3e4 + 1e3 * rng.standard_normal((3, t.size)), fs, np.array([29.7e3, 28.1e3, 1 / 3]),
                      2, ["ws1", "ws2", "ws3"])
    p = write_forces_csv(tmp_path / "f.csv", rec)
    back, warnings = read_forces_csv(p)
    assert warnings == []
    assert back.fs_hz == fs and back.contacts_per_row == 2 and back.names == rec.names
    assert np.array_equal(back.force_n, rec.force_n) and np.array_equal(back.static_n, rec.static_n)
    assert np.array_equal(back.time_s, rec.time_s)
    assert read_csv(p).channels[-1] == "contacts_per_row"     # the project's reader reads it as it is


def test_an_older_forces_csv_is_read_with_a_warning(tmp_path):
    fs = 2000.0
    t = np.arange(500) / fs
    data = np.column_stack([t, 29.7e3 + 10 * np.sin(2 * np.pi * 50 * t), 28.1e3 + 5 * np.cos(2 * np.pi * 40 * t)])
    np.savetxt(tmp_path / "old.csv", data, delimiter=",", header="time_s,ws1_n,ws2_n", comments="",
               fmt=["%.6f", "%.2f", "%.2f"])
    rec, warnings = read_forces_csv(tmp_path / "old.csv")
    assert any("first sample" in w for w in warnings) and any("2 wheel/rail contacts" in w for w in warnings)
    assert list(rec.static_n) == [29700.0, 28105.0] and rec.contacts_per_row == 2
    assert rec.fs_hz == pytest.approx(fs, rel=1e-9)


def test_an_inconsistent_forces_csv_is_an_error_naming_the_column(tmp_path):
    from railvib.io.tabular import RecordError
    p = tmp_path / "f.csv"
    p.write_text("time_s,ws1_n,ws1_static_n,contacts_per_row\n0,1,5,2\n0.001,2,6,2\n")
    with pytest.raises(RecordError, match="ws1_static_n"):
        read_forces_csv(p)
    p.write_text("time_s,ws1_n,ws2_n,ws1_static_n,contacts_per_row\n0,1,1,5,2\n0.001,2,2,5,2\n")
    with pytest.raises(RecordError, match="ws2_static_n"):
        read_forces_csv(p)
    p.write_text("time_s,ws1_n,ws1_static_n,contacts_per_row\n0,1,5,1.5\n0.001,2,5,1.5\n")
    with pytest.raises(RecordError, match="contacts_per_row"):
        read_forces_csv(p)


SIM = ["--vehicle", "t2006", "--speed-kmh", "30", "--defect", "pulse", "--height-mm", "1", "--length-mm", "5"]


@pytest.fixture(scope="module")
def passage_files(tmp_path_factory):
    """railvib simulate at 2048 Hz and at its full rate, a mobility file and a site with it."""
    from railvib.cli.simulate import main as simulate_main
    d = tmp_path_factory.mktemp("pipeline")
    assert simulate_main(SIM + ["--sample-rate-hz", "2048", "--out", str(d / "f2048.csv")]) == 0
    assert simulate_main(SIM + ["--out", str(d / "ffull.csv")]) == 0
    sdof_mobility(receivers=("geo/z", "geo2/x")).save(d / "m.npz")
    (d / "site.yaml").write_text("site: s\ndefect: {type: pulse, height_mm: 1.0, length_mm: 5.0}\n"
                                 "mobility_file: m.npz\nreceivers:\n  - {sensor_id: geo2, axis: x}\n"
                                 "  - {sensor_id: geo, axis: z}\n")
    return d


def read_exact_csv(path):
    lines = path.read_text().splitlines()
    return lines[0].split(","), np.array([[float(c) for c in ln.split(",")] for ln in lines[1:]])


def test_the_node_and_railvib_predict_give_the_same_prediction_bit_for_bit(passage_files, capsys):
    from nodes.simulator import site_prediction
    from railvib.physics import Defect, simulate_passage
    from railvib.cli.predict import predict_main
    from railvib.prediction.site import load_site
    d = passage_files
    res = simulate_passage("t2006", "ballasted", Defect("pulse", 1e-3, 5e-3), 30 / 3.6)
    rec, names, v_node = site_prediction(res, load_site(d / "site.yaml"), 2048.0)
    assert names == ["geo2/x", "geo/z"]
    # the CSV of railvib simulate --sample-rate-hz 2048 holds the node's forces, exactly
    csv_rec, warnings = read_forces_csv(d / "f2048.csv")
    assert warnings == [] and csv_rec.fs_hz == 2048.0
    assert np.array_equal(csv_rec.force_n, rec.force_n) and np.array_equal(csv_rec.static_n, res.static_wheel_load_n)
    capsys.readouterr()
    # railvib predict on it, and on the full-rate CSV resampled by railvib predict itself
    for forces, extra in [("f2048.csv", []), ("ffull.csv", ["--sample-rate-hz", "2048"])]:
        assert predict_main(["--forces", str(d / forces), "--mobility", str(d / "m.npz"), "--json",
                             "--out", str(d / "v.csv"), *extra]) == 0
        rep = json.loads(capsys.readouterr().out)
        header, data = read_exact_csv(d / "v.csv")
        assert header == ["time_s", "geo/z_m_s", "geo2/x_m_s"]
        assert np.array_equal(data[:, 0], rec.time_s)
        assert np.array_equal(data[:, 1], v_node[1]) and np.array_equal(data[:, 2], v_node[0]), forces
        assert rep["forces"]["contacts_per_row"] == 2 and rep["forces"]["sample_rate_hz"] == 2048.0
    # and the physics: the SDOF driven by the dynamic force of both rails, at the full rate, by hand
    f_dyn = 2 * (res.force_n - res.static_wheel_load_n[:, None]).sum(axis=0)
    v_ref = sdof_response(f_dyn, res.sample_rate_hz)
    assert rep["receivers"]["geo/z"]["ppv_mm_s"] == pytest.approx(np.max(np.abs(v_ref)) * 1e3, rel=0.02)


@pytest.mark.parametrize("rate, message", [
    ("0", "--sample-rate-hz"), ("nan", "--sample-rate-hz"), ("-5", "--sample-rate-hz"),
    ("4096", "--sample-rate-hz must be in (0, 2048]"), ("150", "expected at least 200 Hz")])
def test_predict_rejects_a_bad_sample_rate(passage_files, rate, message, capsys):
    from railvib.cli.predict import predict_main
    d = passage_files
    assert predict_main(["--forces", str(d / "f2048.csv"), "--mobility", str(d / "m.npz"),
                         "--sample-rate-hz", rate]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0]


def test_predict_reads_an_older_csv_with_a_warning(passage_files, tmp_path, capsys):
    from railvib.cli.predict import predict_main
    d = passage_files
    header, data = read_exact_csv(d / "f2048.csv")
    k = 1 + header[1:].index("ws6_n") + 1                       # time_s, ws1_n … ws6_n only
    np.savetxt(tmp_path / "old.csv", data[:, :k], delimiter=",", header=",".join(header[:k]), comments="",
               fmt="%.6f")
    assert predict_main(["--forces", str(tmp_path / "old.csv"), "--mobility", str(d / "m.npz"), "--json"]) == 0
    out = capsys.readouterr()
    assert "warning" in out.err and "first sample" in out.err
    assert any("first sample" in w for w in json.loads(out.out)["warnings"])


def test_force_record_of_a_passage_result_keeps_its_static_load_and_contacts():
    from railvib.physics import Defect, simulate_passage
    res = simulate_passage("t2006", "ballasted", Defect("pulse", 1e-3, 5e-3), 30 / 3.6)
    full = force_record(res)
    assert full.fs_hz == res.sample_rate_hz and np.array_equal(full.force_n, res.force_n)
    assert np.array_equal(full.total_dynamic_force_n(), res.total_dynamic_force_n())
    rec = force_record(res, 2048.0)
    assert rec.contacts_per_row == res.contacts_per_row == 2
    assert np.array_equal(rec.static_n, res.static_wheel_load_n)
    # the dynamic impulse of the passage is kept by the resampling (it runs out 0.5 s: the ends are at rest)
    f_dyn = res.total_dynamic_force_n()
    imp_full = np.sum(f_dyn) / res.sample_rate_hz
    imp = np.sum(rec.total_dynamic_force_n()) / 2048.0
    assert imp == pytest.approx(imp_full, abs=1e-6 * np.sum(np.abs(f_dyn)) / res.sample_rate_hz)


# ---------------------------------------------------------------------------------------------
# a drop test on each rail: each rail's force through its own mobility

def _two_mobilities():
    from railvib.prediction.synthetic_site import seed_like_site_mobility
    near = seed_like_site_mobility({"a/z": 5.0, "b/z": 9.0})
    far = seed_like_site_mobility({"a/z": 6.4, "b/z": 10.4})  # the far rail 1.435 m further away
    return near, far


def test_rail_mobilities_of_equal_halves_give_the_one_mobility_prediction():
    """M·F_left + M·F_right = M·(2F) for the half vehicle: bit-for-bit up to rounding."""
    from railvib.physics import Defect, simulate_passage
    from railvib.prediction.predict import RailMobilities, predict_passage
    near, _ = _two_mobilities()
    res = simulate_passage("t2006", "ballasted", Defect("pulse", 1e-3, 5e-3), 30 / 3.6, duration_s=1.3)
    _, v1 = predict_passage(res, near, fs_out=2048.0)
    _, v2 = predict_passage(res, RailMobilities(near, near), fs_out=2048.0)
    np.testing.assert_allclose(v2, v1, rtol=0, atol=1e-12 * np.abs(v1).max())


def test_a_one_rail_passage_goes_through_each_rails_mobility():
    """Defect on the left rail: v = M_left · Σ(left rows) + M_right · Σ(right rows), computed
    here row group by row group with the single-mobility primitive."""
    from railvib.physics import Defect, simulate_passage
    from railvib.prediction.predict import RailMobilities, force_record, predict_passage, predict_velocity
    near, far = _two_mobilities()
    res = simulate_passage("t2006", "ballasted", Defect("pulse", 1e-3, 5e-3, rails="left"), 30 / 3.6,
                           duration_s=1.3)
    rec = force_record(res, 2048.0)
    assert rec.rails[:2] == ["left", "right"] and rec.contacts_per_row == 1
    dyn = rec.force_n - rec.static_n[:, None]
    left = dyn[[i for i, r in enumerate(rec.rails) if r == "left"]].sum(axis=0)
    right = dyn[[i for i, r in enumerate(rec.rails) if r == "right"]].sum(axis=0)
    ref = predict_velocity(near, left, 2048.0, static_n=0.0) + predict_velocity(far, right, 2048.0, static_n=0.0)
    _, v = predict_passage(res, RailMobilities(near, far), fs_out=2048.0)
    np.testing.assert_allclose(v, ref, rtol=0, atol=1e-12 * np.abs(ref).max())
    # the defect rail dominates: with the far rail's mobility for both, the prediction is lower
    _, v_far = predict_passage(res, RailMobilities(far, far), fs_out=2048.0)
    assert np.abs(v_far).max() < np.abs(v).max()


def test_site_with_a_drop_test_on_each_rail(tmp_path):
    import pytest as _pytest
    from railvib.config import ConfigError
    from railvib.prediction.predict import RailMobilities
    from railvib.prediction.site import load_site
    near, far = _two_mobilities()
    near.save(tmp_path / "near.npz")
    far.save(tmp_path / "far.npz")
    body = ("site: s\ndefect: {type: step_up, height_mm: 1}\n"
            "receivers:\n  - {sensor_id: a, axis: z}\n  - {sensor_id: b, axis: z}\n")
    (tmp_path / "s.yaml").write_text(body + "mobility_files: {left: near.npz, right: far.npz}\n")
    site = load_site(tmp_path / "s.yaml")
    assert isinstance(site.prediction_mobility, RailMobilities) and site.prediction_mobility.receivers == ["a/z", "b/z"]
    (tmp_path / "one.yaml").write_text(body + "mobility_file: near.npz\n")
    one = load_site(tmp_path / "one.yaml")
    assert one.rail_mobilities is None and one.prediction_mobility is one.mobility
    from railvib.prediction.synthetic_site import seed_like_site_mobility
    seed_like_site_mobility({"a/z": 5.0}).save(tmp_path / "other.npz")
    (tmp_path / "bad.yaml").write_text(body + "mobility_files: {left: near.npz, right: other.npz}\n")
    with _pytest.raises(ConfigError, match="mobility_files"):
        load_site(tmp_path / "bad.yaml")


def test_a_plain_drop_test_column_meets_the_sites_vertical_receiver(tmp_path, capsys):
    """A drop test CSV `time,force,geo` gives a mobility receiver `geo`; a record's plain column `geo`
    is the vertical axis `geo/z`; a site naming {sensor_id: geo, axis: z} takes the one for the other
    (issue 23 item 13), in the site and so in predict --site, analyze --site and report --site. A
    horizontal axis or another sensor still fails, naming the file's receivers."""
    import pytest as _pytest
    from railvib.cli.predict import predict_main
    from railvib.config import ConfigError
    from railvib.prediction.site import load_site
    from railvib.prediction.synthetic_site import seed_like_site_mobility
    seed_like_site_mobility({"geo": 8.0}).save(tmp_path / "m.npz")
    body = "site: s\ndefect: {type: step_up, height_mm: 1}\nmobility_file: m.npz\nreceivers:\n"
    (tmp_path / "s.yaml").write_text(body + "  - {sensor_id: geo, axis: z}\n")
    site = load_site(tmp_path / "s.yaml")
    assert site.mobility.receivers == ["geo/z"] and site.receivers[0].name == "geo/z"
    assert site.mobility_rows() == [0]
    assert predict_main(["--vehicle", "t2006", "--defect", "step_up", "--speed-kmh", "30",
                         "--site", str(tmp_path / "s.yaml"), "--no-interval"]) == 0
    assert capsys.readouterr().out.startswith("geo/z: predicted PPV")
    for axis, sid in (("x", "geo"), ("z", "other")):
        (tmp_path / "bad.yaml").write_text(body + f"  - {{sensor_id: {sid}, axis: {axis}}}\n")
        with _pytest.raises(ConfigError, match=r"a receiver of m\.npz \(geo\)"):
            load_site(tmp_path / "bad.yaml")
