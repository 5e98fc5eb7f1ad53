"""``railvib simulate`` (railvib.physics.cli.main), called directly."""
import csv
import json

import pytest
import yaml

from railvib.physics.cli import main

ARGS = ["--vehicle", "t2006", "--speed-kmh", "30", "--defect", "pulse", "--height-mm", "1", "--length-mm", "5"]


def test_json_summary_and_csv_and_plot(tmp_path, capsys):
    out, png = tmp_path / "forces.csv", tmp_path / "forces.png"
    assert main(ARGS + ["--track", "ballasted", "--json", "--out", str(out), "--plot", str(png),
                        "--sample-rate-hz", "5000"]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    assert len(lines) == 1
    doc = json.loads(lines[0])
    assert [w["name"] for w in doc["wheelsets"]] == ["ws1", "ws2", "ws3", "ws4", "ws5", "ws6"]
    assert doc["wheelsets"][0]["impact_time_s"] == pytest.approx(0.98)
    assert all(w["peak_force_kn"] > doc["static_wheel_load_kn"] for w in doc["wheelsets"])
    # vehicle weight 35.7 t on 12 wheels
    assert doc["static_wheel_load_kn"] == pytest.approx(35.7 * 9.80665 / 12, rel=1e-3)
    with open(out) as fh:
        rows = list(csv.reader(fh))
    assert rows[0] == ["time_s", "ws1_n", "ws2_n", "ws3_n", "ws4_n", "ws5_n", "ws6_n"]
    assert float(rows[2][0]) - float(rows[1][0]) == pytest.approx(2e-4)
    peak = max(float(r[1]) for r in rows[1:])  # every 5th step: at most the true peak
    assert doc["static_wheel_load_kn"] < peak / 1e3 <= doc["wheelsets"][0]["peak_force_kn"] + 1e-3
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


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
