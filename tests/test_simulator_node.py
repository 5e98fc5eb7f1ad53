"""The simulator node over DDS: an announced passage gets its forces, from the cache the second time,
a detected passage (no vehicle, no speed) gets the line's defaults, a bad request is reported."""
import json
import math
import subprocess
import sys
import time

import numpy as np
import pytest

from railvib.physics import Defect, simulate_passage
from tests.conftest import ROOT, start, stop


def announce(env, *args):
    return subprocess.run([sys.executable, "-m", "railvib.cli", "announce", *args], env=env, cwd=ROOT,
                          capture_output=True, text=True, timeout=120)


def test_announced_passage_gets_predicted_forces(ros_env):
    sim = start(["-m", "nodes.simulator", "--ros-args", "-p", "output_rate_hz:=2048.0"], ros_env)
    sub = start(["-m", "nodes.echo", "/railvib/forces", "--timeout", "90", "--count", "2"], ros_env)
    diag = start(["-m", "nodes.echo", "/diagnostics", "--timeout", "90"], ros_env)
    time.sleep(2.0)
    out = announce(ros_env, "--vehicle", "t2006", "--speed-kmh", "30", "--defect", "pulse", "--height-mm", "1",
                   "--length-mm", "5", "--wait-forces", "60")
    assert out.returncode == 0, out.stderr
    out2 = announce(ros_env, "--vehicle", "no_such_tram", "--speed-kmh", "30", "--wait-forces", "5")
    assert out2.returncode == 2 and "no_such_tram" in out2.stderr   # the simulator's reason
    out3 = announce(ros_env, "--vehicle", "t2006", "--speed-kmh", "30", "--wait-forces", "60")
    assert out3.returncode == 0
    forces_out, _ = sub.communicate(timeout=120)
    time.sleep(1.5)
    stop(sim)
    d_out, _ = stop(diag)
    forces = [json.loads(x)["msg"] for x in forces_out.splitlines()]
    assert len(forces) == 2
    f = forces[0]
    ref = simulate_passage("t2006", "ballasted", Defect("pulse", 1e-3, 5e-3), 30 / 3.6)
    assert f["vehicle"] == "t2006" and f["speed"] == pytest.approx(30 / 3.6)
    assert f["sample_rate"] == 2048.0 and len(f["wheelsets"]) == 6
    assert [w["impact_time"] for w in f["wheelsets"]] == pytest.approx(list(ref.impact_time_s))
    assert [w["peak_force"] for w in f["wheelsets"]] == pytest.approx(list(ref.peak_force_n), rel=1e-6)
    assert f["static_wheel_load"] == pytest.approx(float(np.mean(ref.static_wheel_load_n)), rel=1e-6)
    # the history is band-limited to the output rate (the impact's peak is in peak_force), but it keeps
    # the impulse of each impact: ∫(F − F0) dt over ±50 ms around the first impact, to 1 %
    hist = np.array(f["wheelsets"][0]["force"], dtype=float)
    assert hist.size == pytest.approx(ref.time_s[-1] * 2048, abs=3)
    # the core's resampler (the one of railvib simulate --sample-rate-hz and railvib predict)
    from railvib.prediction.predict import force_record
    rec = force_record(ref, 2048.0)
    for w, row in zip(f["wheelsets"], rec.force_n):
        assert np.array_equal(np.array(w["force"], dtype=np.float32), row.astype(np.float32))
    t_imp = ref.impact_time_s[0]
    t_out = np.arange(hist.size) / 2048.0
    win_out = np.abs(t_out - t_imp) < 0.05
    win_ref = np.abs(ref.time_s - t_imp) < 0.05
    f0 = ref.static_wheel_load_n[0]
    imp_out = np.sum(hist[win_out] - f0) / 2048.0
    imp_ref = np.trapezoid(ref.force_n[0][win_ref] - f0, ref.time_s[win_ref])
    assert imp_out == pytest.approx(imp_ref, rel=0.01, abs=0.5)
    st = [s for line in d_out.splitlines() for s in json.loads(line)["msg"]["status"] if s["name"] == "railvib simulator"]
    vals = {kv["key"]: kv["value"] for kv in st[-1]["values"]}
    assert vals["computed"] == "1" and vals["cache_hits"] == "1" and vals["failed"] == "1"
    assert any("no_such_tram" in s["message"] and s["level"] == 2 for s in st)   # ERROR for the failed request
    assert "no_such_tram" in vals["last_error"] and st[-1]["level"] == 0           # OK after the next good one
    assert math.isfinite(float(vals["last_compute_s"]))


def test_bad_default_vehicle_stops_the_node_with_a_config_error(ros_env):
    out = subprocess.run([sys.executable, "-m", "nodes.simulator", "--ros-args", "-p", "vehicle:=no_such_tram"],
                         env=ros_env, cwd=ROOT, capture_output=True, text=True, timeout=60)
    assert out.returncode == 2 and "no_such_tram" in out.stderr
