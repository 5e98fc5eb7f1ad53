"""``railvib run NODE --param k=v``: one node without a campaign file. Bad parameters are refused as a
campaign's are (one line naming the parameter, exit code 2, nothing starts); over DDS (own domain)
a sensor driver and a recorder started this way record the driver's chunks."""
from __future__ import annotations

import signal
import subprocess
import sys

import pytest

from tests.conftest import ROOT, start, stop
from tests.helpers.records import burst, sensors_yaml, write_csv
from tests.helpers.waits import echo_to_file


def railvib(*args, env=None):
    return subprocess.run([sys.executable, "-m", "railvib.cli", "run", *map(str, args)], cwd=ROOT, env=env,
                          capture_output=True, text=True, timeout=60)


@pytest.mark.parametrize("args, named", [
    (["comparator", "--param", "bogus=1"], "--param bogus"),
    (["comparator", "--param", "line=7"], "--param line=7"),
    (["recorder", "--param", "split_size_mb=abc"], "--param split_size_mb"),
    (["sensor_driver"], "--param sensors_file"),
    (["sensor_driver", "--param", "sensors_file=no_such.yaml"], "--param sensors_file"),
    (["comparator", "--param", "line"], "--param 'line'"),
    (["comparator", "--param", "line=1", "--param", "line=2"], "--param line"),
    (["comparator", "--name", "9x"], "--name"),
    (["no_such_node"], "no_such_node"),
])
def test_a_bad_parameter_is_one_line_naming_it_with_exit_code_2(args, named, ros_env):
    r = railvib(*args, env=ros_env)
    assert r.returncode == 2, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and named in lines[0] and "Traceback" not in r.stderr, r.stderr


def test_list_shows_every_parameter_of_the_node():
    from railvib.node_specs import NODE_PARAMETERS
    r = railvib("recorder", "--list")
    assert r.returncode == 0
    assert [ln.split(" ", 1)[0] for ln in r.stdout.splitlines()] == list(NODE_PARAMETERS["recorder"])


def test_a_driver_and_a_recorder_started_with_run_record_every_chunk(ros_env, tmp_path):
    fs, dur, chunk_s = 512.0, 3.0, 0.05
    t, v = burst(fs, dur, 2e-3, at_s=1.5)
    sens = sensors_yaml(tmp_path / "s.yaml", write_csv(tmp_path / "rec.csv", t, {"z": v}), sensor_id="geo1",
                        pace="realtime", chunk_s=chunk_s)
    bags = tmp_path / "bags"
    diag, seen = echo_to_file(ros_env, tmp_path / "diag.jsonl", "/diagnostics")
    rec = start(["-m", "railvib.cli", "run", "recorder", "--param", f"bags_dir={bags}", "--param", "campaign=runtest",
                 "--param", "topics=/railvib/sensors/geo1"], ros_env)
    # the driver stays up after its replay (exit_when_done false), so a recorder that discovers it
    # late (a loaded machine) still gets every chunk from the transient-local history
    drv = start(["-m", "railvib.cli", "run", "sensor_driver", "--param", f"sensors_file={sens}",
                 "--param", "exit_when_done=false", "--name", "daq_run"], ros_env)
    # the recorder says it holds every chunk (its own count; the bag is read independently below)
    want = int(round(dur / chunk_s))
    seen.wait_status("railvib recorder: /railvib/sensors/geo1", lambda _l, _m, v: int(v["held"]) >= want,
                     alive=(rec, drv))
    rec.send_signal(signal.SIGINT)          # Ctrl-C: railvib run passes it on to the node
    rec.wait(30)
    _out, err = stop(rec)
    assert rec.returncode == 0, err
    drv.send_signal(signal.SIGINT)
    drv.wait(30)
    assert stop(drv) and drv.returncode == 0
    stop(diag)
    assert "ROS domain " + ros_env["ROS_DOMAIN_ID"] in err
    from rosbags.rosbag2 import Reader      # an independent reader of the bag
    bag = next((bags / "runtest").iterdir())
    with Reader(bag) as r:
        n = sum(1 for c, _t, _raw in r.messages() if c.topic == "/railvib/sensors/geo1")
    assert n == want                         # 3 s in 0.05 s chunks: 60, none lost on localhost


def test_fuzz_param_texts_are_parsed_or_refused_with_a_value_error():
    """Any --param text: a params mapping, or a ValueError (one line naming --param); nothing else."""
    from hypothesis import given, settings, strategies as st
    from railvib.cli.run import parse_params
    from railvib.node_specs import NODE_PARAMETERS
    keys = st.sampled_from(list(NODE_PARAMETERS["comparator"]) + ["bogus", "", " line"])
    texts = st.one_of(st.text(max_size=30), st.tuples(keys, st.text(max_size=20)).map(lambda kv: f"{kv[0]}={kv[1]}"))

    @settings(deadline=None, max_examples=300)
    @given(st.lists(texts, max_size=4))
    def check(items):
        try:
            out = parse_params("comparator", items)
        except ValueError as exc:
            assert str(exc).startswith("--param") and "\n" not in str(exc)
            return
        assert len(out) == len(items)
    check()
