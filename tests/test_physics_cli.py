"""``railvib simulate`` (railvib.cli.simulate.main), called directly."""
import csv
import json

import numpy as np
import pytest
import yaml

from railvib.cli.simulate import main

ARGS = ["--vehicle", "t2006", "--speed-kmh", "30", "--defect", "pulse", "--height-mm", "1", "--length-mm", "5"]


def test_json_summary_and_csv_and_plot(tmp_path, capsys):
    out, png = tmp_path / "forces.csv", tmp_path / "forces.png"
    assert main(ARGS + ["--track", "ballasted", "--json", "--out", str(out), "--plot", str(png),
                        "--sample-rate-hz", "2048"]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    assert len(lines) == 1
    doc = json.loads(lines[0])
    names = ["ws1", "ws2", "ws3", "ws4", "ws5", "ws6"]
    assert [w["name"] for w in doc["wheelsets"]] == names
    assert doc["wheelsets"][0]["impact_time_s"] == pytest.approx(0.98)
    assert all(w["peak_force_kn"] > doc["static_wheel_load_kn"] for w in doc["wheelsets"])
    # vehicle weight 35.7 t on 12 wheels
    assert doc["static_wheel_load_kn"] == pytest.approx(35.7 * 9.80665 / 12, rel=1e-3)
    assert doc["sample_rate_hz"] == 2048.0 and doc["simulation_rate_hz"] == pytest.approx(1 / doc["dt_s"])
    assert doc["contacts_per_row"] == 2
    with open(out) as fh:
        rows = list(csv.reader(fh))
    assert rows[0] == (["time_s"] + [f"{n}_n" for n in names] + [f"{n}_static_n" for n in names]
                       + ["contacts_per_row"])
    # exactly 2048 Hz: t_k = k / 2048 (exact binary fractions), up to the end of the simulation
    t = np.array([float(r[0]) for r in rows[1:]])
    assert np.array_equal(t, np.arange(t.size) / 2048.0)
    # the whole simulation: it runs out 0.5 s after the last wheelset reached the defect
    assert t[-1] == pytest.approx(doc["wheelsets"][-1]["impact_time_s"] + 0.5, abs=0.01)
    # low-passed at 1024 Hz: below the true peak (the impact lasts ~1 ms), well above the static load
    for j, w in enumerate(doc["wheelsets"]):
        peak = max(float(r[1 + j]) for r in rows[1:]) / 1e3
        assert peak == pytest.approx(w["csv_peak_force_kn"], abs=1e-3)
        assert w["static_load_kn"] + 20 < peak < w["peak_force_kn"]
        assert float(rows[1][7 + j]) / 1e3 == pytest.approx(w["static_load_kn"], abs=1e-3)
    assert {r[-1] for r in rows[1:]} == {"2"}
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_without_sample_rate_the_csv_holds_every_step(tmp_path, capsys):
    out = tmp_path / "forces.csv"
    assert main(ARGS + ["--json", "--out", str(out)]) == 0
    doc = json.loads(capsys.readouterr().out)
    from railvib.io.tabular import read_csv
    rec = read_csv(out)
    assert rec.fs_hz == pytest.approx(1 / doc["dt_s"], rel=1e-9) and doc["sample_rate_hz"] == doc["simulation_rate_hz"]
    assert "csv_peak_force_kn" not in doc["wheelsets"][0]
    for j, w in enumerate(doc["wheelsets"]):   # every step: the true peak is in the CSV
        assert rec.v_m_s[j].max() / 1e3 == pytest.approx(w["peak_force_kn"], abs=1e-3)


def test_text_summary(capsys):
    assert main(["--vehicle", "t2006", "--speed-kmh", "20", "--defect", "step_down", "--track", "slab"]) == 0
    out = capsys.readouterr().out
    assert "T2006" in out and "ws6" in out


@pytest.mark.parametrize("args, message", [
    (["--vehicle", "tram9000", "--speed-kmh", "30", "--defect", "pulse"], "unknown vehicle"),
    (["--vehicle", "t2006", "--speed-kmh", "30", "--defect", "crater"], "unknown defect type"),
    (["--vehicle", "t2006", "--speed-kmh", "-30", "--defect", "pulse"], "speed"),
    (["--vehicle", "t2006", "--speed-kmh", "5000", "--defect", "pulse"], "speed"),
    (["--vehicle", "t2006", "--speed-kmh", "30", "--defect", "pulse", "--length-mm", "1e6"], "longer than"),
    (["--vehicle", "t2006", "--speed-kmh", "fast", "--defect", "pulse"], "invalid float"),
    (["--vehicle", "t2006", "--speed-kmh", "30", "--defect", "pulse", "--track", "gravel"], "unknown track"),
    (["--speed-kmh", "30", "--defect", "pulse"], "--vehicle"),
    (ARGS + ["--sample-rate-hz", "0"], "--sample-rate-hz"),
    (ARGS + ["--sample-rate-hz", "-2048"], "--sample-rate-hz"),
    (ARGS + ["--sample-rate-hz", "nan"], "--sample-rate-hz"),
    (ARGS + ["--sample-rate-hz", "inf"], "--sample-rate-hz"),
    (ARGS + ["--sample-rate-hz", "30000"], "--sample-rate-hz must be in (0, 25000] Hz"),
    (ARGS + ["--sample-rate-hz", "fast"], "--sample-rate-hz"),
])
def test_bad_input_is_one_line_and_exit_code_2(args, message, capsys):
    assert main(args) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0]


def test_bad_vehicle_yaml_names_file_and_field(tmp_path, capsys):
    from railvib.config import CONFIG_DIR
    data = yaml.safe_load((CONFIG_DIR / "vehicles" / "t2006.yaml").read_text())
    data["bodies"][0]["mass_kg"] = -5.0
    p = tmp_path / "bad.yaml"
    p.write_text(yaml.safe_dump(data))
    assert main(["--vehicle", str(p), "--speed-kmh", "30", "--defect", "pulse"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and str(p) in err[0] and "bodies[0].mass_kg" in err[0]


def test_a_defect_on_one_rail_gives_two_rows_per_wheelset_that_predict_reads(tmp_path, capsys):
    """--rails left: the two-rail model; the CSV has one uniquely named column per wheel and
    contacts_per_row 1, and railvib predict reads it (its force is the sum over the 12 contacts)."""
    from railvib.prediction.predict import read_forces_csv
    out = tmp_path / "f.csv"
    assert main(ARGS + ["--rails", "left", "--json", "--out", str(out), "--sample-rate-hz", "2048"]) == 0
    doc = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert doc["rails"] == "left" and doc["contacts_per_row"] == 1
    rows = {w["name"]: w for w in doc["wheelsets"]}
    assert set(rows) == {f"ws{i}_{r}" for i in range(1, 7) for r in ("left", "right")}
    assert rows["ws1_left"]["rail"] == "left" and rows["ws1_right"]["rail"] == "right"
    assert rows["ws1_left"]["peak_force_kn"] > 2 * rows["ws1_right"]["peak_force_kn"]  # the defect is on the left
    rec, warnings = read_forces_csv(out)
    assert warnings == [] and rec.contacts_per_row == 1 and len(rec.names) == 12
    # vehicle weight 35.7 t on the 12 contacts
    assert rec.static_n.sum() == pytest.approx(35.7e3 * 9.80665, rel=1e-6)
