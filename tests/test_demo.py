"""The README's main job end to end: five processes over DDS, a bag, and the hybrid prediction
agreeing with the 'measured' site (the demo site is a modal ground model that railvib only sees
through a drop-weight test)."""
import json
import subprocess
import sys

import pytest

from tests.conftest import ROOT


def test_railvib_demo_end_to_end(ros_env, tmp_path):
    out = subprocess.run([sys.executable, "-m", "railvib.cli", "demo", "--out", str(tmp_path / "demo")], env=ros_env,
                         cwd=ROOT, capture_output=True, text=True, timeout=240)
    assert out.returncode == 0, out.stdout[-3000:] + out.stderr[-3000:]
    events = [json.loads(x) for x in (tmp_path / "demo" / "alarms.jsonl").read_text().splitlines()]
    alarms = [e["msg"] for e in events if e["topic"] == "/railvib/alarms"]
    measured = [a for a in alarms if a["standard"] == "DIN 4150-3" and a["source"] == 0]
    assert [a["severity"] for a in measured] == [2, 3]                 # one ALARM, one CLEAR
    assert any(a["source"] == 1 and a["severity"] == 2 for a in alarms)  # and a PREDICTED alarm
    passages = [e["msg"] for e in events if e["topic"] == "/railvib/passages"]
    final = passages[-1]
    for s in final["sensors"]:
        assert s["predicted_ppv"] == pytest.approx(s["measured_ppv"], rel=0.10), s
        assert s["predicted_kb_fmax"] == pytest.approx(s["measured_kb_fmax"], rel=0.15), s
    forces = [e["msg"] for e in events if e["topic"] == "/railvib/forces"]
    assert len(forces) == 1 and len(forces[0]["wheelsets"]) == 6
    assert (tmp_path / "demo" / "analysis.png").stat().st_size > 50_000
    assert "100.000 %" in out.stdout   # bag completeness of both sensors
    # the bag analyzed offline finds the same passage (same id: the bag names its campaign) and peaks
    from railvib.analyze import analyze_bag
    from railvib.evaluation import EvaluationSettings
    bag = next((tmp_path / "demo" / "demo").iterdir())
    offline = analyze_bag(bag, EvaluationSettings())
    assert [p["passage_id"] for p in offline["passages"]] == [passages[0]["passage_id"]]
    live_rows = {(s["sensor_id"], s["axis"]): s["measured_ppv"] for s in passages[0]["sensors"]}
    for sid, axis, ppv, _kb in offline["passages"][0]["sensors"]:
        assert ppv == pytest.approx(live_rows[(sid, axis)], rel=1e-9)
