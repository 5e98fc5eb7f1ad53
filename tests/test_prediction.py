"""Transfer mobility and prediction against closed forms: a single-degree-of-freedom receiver
(mass m, spring k, damper c) has the velocity mobility M(f) = jω / (k − mω² + jωc); its
time response to any force comes independently from scipy.signal.lsim."""
import numpy as np
import pytest
from scipy import signal

from railvib.prediction import Mobility, estimate_mobility, predict_velocity

M_KG, F0_HZ, ZETA = 2000.0, 20.0, 0.08
K = M_KG * (2 * np.pi * F0_HZ) ** 2
C = 2 * ZETA * np.sqrt(K * M_KG)
SYSTEM = signal.lti([1.0, 0.0], [M_KG, C, K])     # velocity / force


def analytic_mobility(f):
    w = 2 * np.pi * f
    return 1j * w / (K - M_KG * w ** 2 + 1j * w * C)


def time_response(force, fs):
    t = np.arange(force.size) / fs
    _, v, _ = signal.lsim(SYSTEM, force, t)
    return v


def gaussian_pulses(fs, duration_s, times_s, amps, width_s=0.004):
    t = np.arange(int(duration_s * fs)) / fs
    f = np.zeros_like(t)
    for t0, a in zip(times_s, amps):
        f += a * np.exp(-((t - t0) / width_s) ** 2)
    return t, f


def test_prediction_matches_the_time_domain_response():
    fs = 2048.0
    fm = np.arange(0, 1024.5, 0.5)
    mob = Mobility(fm, analytic_mobility(np.maximum(fm, 1e-9))[None, :], np.ones((1, fm.size)), ["sdof"], 5, fs)
    # six "wheelsets" hitting a defect (times of seed 001 at 30 km/h), on a static load of 30 kN each
    times = [0.98, 1.19, 1.89, 2.09, 2.79, 2.99]
    t, f_dyn = gaussian_pulses(fs, 4.0, times, [50e3, 45e3, 52e3, 47e3, 50e3, 46e3])
    forces = np.zeros((6, t.size)) + 30e3
    for w, t0 in enumerate(times):  # each wheelset carries its own impact
        forces[w] += 50e3 * np.exp(-((t - t0) / 0.004) ** 2) * [1, .9, 1.04, .94, 1, .92][w]
    v_pred = predict_velocity(mob, forces, fs, band_hz=(0.5, 400.0))[0]
    v_ref = time_response((forces - 30e3).sum(axis=0), fs)
    assert np.max(np.abs(v_pred)) == pytest.approx(np.max(np.abs(v_ref)), rel=0.01)
    assert np.linalg.norm(v_pred - v_ref) / np.linalg.norm(v_ref) < 0.02
    assert f_dyn.size == t.size


def test_mobility_from_a_synthetic_drop_weight_test():
    """Five hits of a 50 kg mass (4 ms force pulses of 20–30 kN), 1 % noise: H1 recovers M(f)."""
    fs = 1024.0
    rng = np.random.default_rng(150)
    times = [1.0, 4.0, 7.0, 10.0, 13.0]
    t, force = gaussian_pulses(fs, 16.0, times, rng.uniform(20e3, 30e3, 5), width_s=0.004)
    v = time_response(force, fs)
    v_meas = v + 0.01 * np.std(v) * rng.standard_normal(v.size)
    f_meas = force + 20.0 * rng.standard_normal(force.size)
    mob = estimate_mobility(f_meas, v_meas[None, :], fs, ["geo"], window_s=2.0, pre_s=0.1)
    assert mob.hits == 5 and mob.rejected == {}
    band = (mob.frequency_hz >= 5) & (mob.frequency_hz <= 80)
    ratio = np.abs(mob.values[0, band]) / np.abs(analytic_mobility(mob.frequency_hz[band]))
    assert np.max(np.abs(ratio - 1)) < 0.05
    assert np.min(mob.coherence[0, band]) > 0.95
    lo, hi = mob.valid_band_hz(0)
    assert lo <= 5 and hi >= 80


def test_too_few_hits_is_an_error():
    fs = 512.0
    t, force = gaussian_pulses(fs, 5.0, [1.0, 3.5], [2e4, 2e4])
    with pytest.raises(ValueError, match="at least 3"):
        estimate_mobility(force, time_response(force, fs)[None, :], fs)


def test_site_and_defects_files_validate_and_resolve(tmp_path):
    from railvib.config import ConfigError
    from railvib.prediction.site import load_site
    fm = np.arange(0, 200.5, 0.5)
    Mobility(fm, analytic_mobility(np.maximum(fm, 1e-9))[None, :], np.ones((1, fm.size)), ["geo/z"], 5,
             1024.0).save(tmp_path / "m.npz")
    (tmp_path / "defects.yaml").write_text("defects:\n  - {id: J12, type: pulse, height_mm: 1.0, length_mm: 5.0, position_m: 12.5}\n")
    site = tmp_path / "site.yaml"
    site.write_text("site: s\ndefect: {file: defects.yaml, id: J12}\nmobility_file: m.npz\n"
                    "receivers:\n  - {sensor_id: geo, axis: z, location: foundation}\n")
    s = load_site(site)
    assert s.defect == {"id": "J12", "type": "pulse", "height_m": 1e-3, "length_m": 5e-3, "position_m": 12.5,
                        "rails": "both"}
    assert s.mobility_rows() == [0]
    site.write_text("site: s\ndefect: {file: defects.yaml, id: J99}\nmobility_file: m.npz\nreceivers: []\n")
    with pytest.raises(ConfigError, match=r"field 'defect.id'.*J12"):
        load_site(site)
    site.write_text("site: s\ndefect: {type: pulse, height_mm: 1}\nmobility_file: m.npz\n"
                    "receivers:\n  - {sensor_id: other, axis: z}\n")
    with pytest.raises(ConfigError, match=r"'receivers\[0\].sensor_id'.*geo/z"):
        load_site(site)
    (tmp_path / "defects.yaml").write_text("defects:\n  - {id: J12, type: wobble, height_mm: 1.0}\n")
    site.write_text("site: s\ndefect: {file: defects.yaml, id: J12}\nmobility_file: m.npz\nreceivers: []\n")
    with pytest.raises(ConfigError, match=r"defects.yaml: field 'defects\[0\].type'"):
        load_site(site)


def test_mobility_and_predict_command_lines(tmp_path, capsys):
    """railvib mobility on a drop-test CSV, then railvib predict on railvib simulate's forces CSV."""
    import json
    from railvib.cli.simulate import main as simulate_main
    from railvib.cli.predict import mobility_main, predict_main
    fs = 2048.0
    rng = np.random.default_rng(3)
    # 2 ms pulses (a hard pad): their force spectrum is within 20 dB up to ≈ 240 Hz, the trusted band
    t, force = gaussian_pulses(fs, 16.0, [1.0, 4.0, 7.0, 10.0, 13.0], rng.uniform(2e4, 3e4, 5), width_s=0.002)
    v = time_response(force, fs)
    np.savetxt(tmp_path / "drop.csv", np.column_stack([t, force, v]), delimiter=",", header="time,force,geo/z",
               comments="", fmt="%.10g")
    assert mobility_main([str(tmp_path / "drop.csv"), "--out", str(tmp_path / "m.npz")]) == 0
    assert "5 of 5 hits used (rejected: none)" in capsys.readouterr().out
    assert simulate_main(["--vehicle", "t2006", "--speed-kmh", "30", "--defect", "pulse", "--height-mm", "1",
                          "--length-mm", "5", "--sample-rate-hz", "2048", "--out", str(tmp_path / "f.csv")]) == 0
    capsys.readouterr()
    assert predict_main(["--forces", str(tmp_path / "f.csv"), "--mobility", str(tmp_path / "m.npz"), "--json",
                         "--out", str(tmp_path / "v.csv")]) == 0
    rep = json.loads(capsys.readouterr().out)["receivers"]["geo/z"]
    header = (tmp_path / "f.csv").read_text().splitlines()[0].split(",")
    data = np.loadtxt(tmp_path / "f.csv", delimiter=",", skiprows=1)
    col = {h: data[:, i] for i, h in enumerate(header)}
    rows = [h for h in header[1:] if not h.endswith("_static_n") and h != "contacts_per_row"]
    static = {h: col[h + "_static_n"][0] if h + "_static_n" in col else col[h][0] for h in rows}
    contacts = col["contacts_per_row"][0] if "contacts_per_row" in col else 1.0
    dyn = contacts * sum(col[h] - static[h] for h in rows)             # the dynamic force on the rails
    v_ref = time_response(dyn, 2048.0)                                 # the SDOF in the time domain
    assert rep["ppv_mm_s"] == pytest.approx(np.max(np.abs(v_ref)) * 1e3, rel=0.05)
    assert predict_main(["--forces", str(tmp_path / "nope.csv"), "--mobility", str(tmp_path / "m.npz")]) == 2
