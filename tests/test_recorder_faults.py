"""Faults of a live recording over DDS: the recorder SIGKILLed and restarted (one bag, no chunk twice,
at most 1 s of data missing, replay timing kept), a driver restarted (the chunks lost while it was
down counted from the sample clock, by the bag and by the comparator alike), a full disk (tmpfs).
Counts are checked against the mcap library's stream reader and rosbags' CDR decoder."""
import json
import math
import signal
import time

import numpy as np
import pytest
import yaml

from railvib.io.bags import bag_info
from tests.conftest import start, stop
from tests.helpers.records import burst, sensors_yaml, write_csv
from tests.test_bag_integrity import TS, TYPE, fill, tmpfs
from tests.test_recording import node

FS, N = 1024.0, 51          # sensors_yaml's 50 ms chunks at 1024 Hz: 51 samples


def bag_chunks(bag, topic):
    """(run_id, sequence, stamp [s], log_time [s]) of every chunk on topic in the files, read
    independently (mcap stream reader up to any damage, rosbags CDR decoder)."""
    from mcap.records import Channel, Message
    from mcap.stream_reader import StreamReader
    out = []
    for f in sorted(bag.glob("*.mcap")):
        chans = {}
        with open(f, "rb") as fh:
            try:
                for r in StreamReader(fh).records:
                    if isinstance(r, Channel):
                        chans[r.id] = r.topic
                    elif isinstance(r, Message) and chans.get(r.channel_id) == topic:
                        m = TS.deserialize_cdr(r.data, TYPE)
                        out.append((m.run_id, m.sequence, m.header.stamp.sec + m.header.stamp.nanosec * 1e-9,
                                    r.log_time / 1e9))
            except Exception:
                pass
    return out


def record_file(tmp_path, name, duration_s, t_offset=0.0):
    t, v = burst(FS, duration_s, 2e-3, f_hz=8.0, at_s=duration_s / 2)
    rec = write_csv(tmp_path / f"{name}.csv", t + t_offset, {"z": v})
    return sensors_yaml(tmp_path / f"{name}.yaml", rec, sensor_id="geo1", pace="realtime")


def test_recorder_sigkilled_and_restarted_continues_its_bag(ros_env, tmp_path):
    bags = tmp_path / "bags"
    sens = record_file(tmp_path, "rec", 14.0)
    rec1 = node("nodes.recorder", ros_env, campaign="fault", bags_dir=str(bags))
    time.sleep(2.5)
    drv = node("nodes.sensor_driver", ros_env, sensors_file=str(sens))
    time.sleep(5.0)
    rec1.send_signal(signal.SIGKILL)
    rec1.wait(10)
    time.sleep(1.5)                       # `railvib up` restarts a node after 1 s
    rec2 = node("nodes.recorder", ros_env, campaign="fault", bags_dir=str(bags))
    drv.wait(40)
    time.sleep(2.0)
    _, err = stop(rec2)
    stop(rec1)
    assert drv.returncode == 0
    dirs = list((bags / "fault").iterdir())
    assert len(dirs) == 1, dirs                                        # one bag, not two
    bag = dirs[0]
    md = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert md["custom_data"]["resumed_count"] == "1" and len(json.loads(md["custom_data"]["resumed_at"])) == 1
    assert len(md["relative_file_paths"]) >= 2 and set(md["relative_file_paths"]) <= {p.name for p in bag.glob("*.mcap")}
    chunks = bag_chunks(bag, "/railvib/sensors/geo1")
    keys = [(r, s) for r, s, _, _ in chunks]
    assert len(keys) == len(set(keys)), "a chunk written twice"
    published = math.ceil(14.0 * FS / N)
    assert {r for r, _ in keys} and len({r for r, _ in keys}) == 1
    seqs = sorted(s for _, s in keys)
    assert seqs[0] == 0 and seqs[-1] == published - 1
    assert published - len(seqs) <= FS / N, f"{published - len(seqs)} chunks missing"   # ≤ 1 s of data
    c = bag_info(bag).completeness["/railvib/sensors/geo1"]
    assert (c["held"], c["expected"]) == (len(seqs), seqs[-1] - seqs[0] + 1)
    assert c["completeness"] == len(seqs) / published
    # replay timing: log times follow the sample clock (history received late is not a burst)
    chunks.sort(key=lambda x: x[1])
    dev = max(abs((lt - chunks[0][3]) - (st - chunks[0][2])) for _, _, st, lt in chunks)
    assert dev < 0.5, f"log time off the sample clock by {dev:.2f} s"
    assert "continuing" in err


def test_driver_restart_loss_counted_by_the_bag_and_the_comparator(ros_env, tmp_path):
    bags = tmp_path / "bags"
    first = record_file(tmp_path, "a", 8.0)
    second = record_file(tmp_path, "b", 4.0, t_offset=10.0)     # the new run's clock starts at 10 s
    rec = node("nodes.recorder", ros_env, campaign="drv", bags_dir=str(bags))
    comp = node("nodes.comparator", ros_env)
    diag = start(["-m", "nodes.echo", "/diagnostics", "--timeout", "45"], ros_env)
    time.sleep(2.5)
    d1 = node("nodes.sensor_driver", ros_env, sensors_file=str(first))
    time.sleep(3.5)
    d1.send_signal(signal.SIGKILL)
    d1.wait(10)
    d2 = node("nodes.sensor_driver", ros_env, sensors_file=str(second))
    d2.wait(30)
    time.sleep(2.5)
    stop(comp)
    stop(rec)
    out, _ = stop(diag)
    bag = next((bags / "drv").iterdir())
    chunks = bag_chunks(bag, "/railvib/sensors/geo1")
    runs = {}
    for r, s, st, _ in chunks:
        runs.setdefault(r, []).append((s, st))
    assert len(runs) == 2
    (r1, a), (r2, b) = sorted(runs.items(), key=lambda kv: min(st for _, st in kv[1]))
    end1 = max(st for _, st in a) + N / FS
    start2 = min(st for _, st in b)
    lost = math.ceil(round((start2 - end1) * FS) / N)              # the sample clock's gap in chunks
    assert lost > 100
    c = bag_info(bag).completeness["/railvib/sensors/geo1"]
    assert c["restarts"] == 1 and c["lost_across_restarts"] == lost and c["duplicates"] == 0
    held = len(a) + len(b)
    expected = (max(s for s, _ in a) - min(s for s, _ in a) + 1) + (max(s for s, _ in b) + 1) + lost
    assert (c["held"], c["expected"]) == (held, expected)
    # the comparator saw the same restart and counted the same loss — or a few chunks more: it
    # subscribes volatile, so the new run's first chunks published before it matched the new driver
    # reach the bag (transient local) but not the comparator, which counts them with the gap
    last = None
    for line in out.splitlines():
        for s in json.loads(line)["msg"]["status"]:
            if s["name"] == "railvib comparator: sensor geo1":
                last = {kv["key"]: kv["value"] for kv in s["values"]}
    assert last is not None
    assert lost <= int(last["lost_across_restarts"]) <= lost + 20 and int(last["restarts"]) == 1   # 20: 1 s


def test_full_disk_at_start_raises_one_alarm_keeps_retrying_and_counts_the_drops(ros_env, tmp_path):
    with tmpfs(tmp_path / "disk") as disk:
        fill(disk)
        bags = disk / "bags"
        (disk / "bags").mkdir(exist_ok=True)
        alarms = start(["-m", "nodes.echo", "/railvib/alarms", "/diagnostics", "--timeout", "30"], ros_env)
        rec = node("nodes.recorder", ros_env, campaign="full", bags_dir=str(bags), retry_period_s=1.0)
        sens = record_file(tmp_path, "rec", 5.0)
        time.sleep(2.5)
        drv = node("nodes.sensor_driver", ros_env, sensors_file=str(sens))
        drv.wait(30)
        time.sleep(3.0)
        assert rec.poll() is None, "the recorder must keep running"
        _, err = stop(rec)
        out, _ = stop(alarms)
        recs = [json.loads(x) for x in out.splitlines()]
        mine = [r["msg"] for r in recs if r["topic"] == "/railvib/alarms" and r["msg"]["standard"] == "railvib recorder"]
        assert len(mine) == 1 and "ENOSPC" in mine[0]["text"], err
        st = [s for r in recs if r["topic"] == "/diagnostics" for s in r["msg"]["status"]
              if s["name"] == "railvib recorder"]
        assert st and all(s["message"].startswith("not recording:") for s in st)
        dropped = int({kv["key"]: kv["value"] for kv in st[-1]["values"]}["dropped_by_recorder"])
        assert dropped >= math.ceil(5.0 * FS / N) - 1
        assert not (bags / "full").exists() or not any((bags / "full").iterdir())   # no empty bag folders


def test_full_disk_while_recording_drops_are_what_bag_info_reports(ros_env, tmp_path):
    with tmpfs(tmp_path / "disk", size="4m") as disk:
        bags = disk / "bags"
        rec = node("nodes.recorder", ros_env, campaign="fill", bags_dir=str(bags), retry_period_s=1.0,
                   topics="[/railvib/sensors/geo1]")
        sens = record_file(tmp_path, "rec", 8.0)
        time.sleep(2.5)
        drv = node("nodes.sensor_driver", ros_env, sensors_file=str(sens))
        time.sleep(3.0)
        fill(disk)
        drv.wait(30)
        time.sleep(2.0)
        _, err = stop(rec)
        bag = next((bags / "fill").iterdir())
        chunks = bag_chunks(bag, "/railvib/sensors/geo1")
        info = bag_info(bag)
        c = info.completeness["/railvib/sensors/geo1"]
        published = math.ceil(8.0 * FS / N)
        assert c["held"] == len({(r, s) for r, s, _, _ in chunks}) and c["held"] < published
        assert c["dropped_by_recorder"] > 0 and c["lost_in_transport"] == 0, c
        assert c["held"] + c["dropped_by_recorder"] == c["expected"] == published
        assert "not recording: ENOSPC" in err
