"""Faults of a live recording over DDS: the recorder SIGKILLed and restarted (one bag, no chunk twice,
at most 1 s of data missing, replay timing kept), a driver restarted (the chunks lost while it was
down counted from the sample clock, by the bag and by the comparator alike), a full disk (tmpfs).
Counts are checked against the mcap library's stream reader and rosbags' CDR decoder."""
import json
import math
import signal

import numpy as np
import pytest
import yaml

from railvib.io.bags import bag_info
from tests.conftest import stop
from tests.helpers.records import burst, sensors_yaml, write_csv
from tests.test_bag_integrity import TS, TYPE, fill, tmpfs
from tests.helpers.waits import echo_to_file, wait_for, watch
from tests.test_recording import node

REC = "railvib recorder: /railvib/sensors/geo1"     # the recorder's status of the sensor topic
COMP = "railvib comparator: sensor geo1"             # the comparator's


def at_least(key, n):
    """A status predicate: the value ``key`` is at least ``n``."""
    return lambda _level, _msg, v: key in v and int(v[key]) >= n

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
    published = math.ceil(14.0 * FS / N)
    diag, seen = echo_to_file(ros_env, tmp_path / "diag.jsonl", "/diagnostics")
    rec1 = node("nodes.recorder", ros_env, campaign="fault", bags_dir=str(bags))
    seen.wait_status("railvib recorder", alive=(rec1, diag))           # up, its bag open
    drv = node("nodes.sensor_driver", ros_env, sensors_file=str(sens))
    seen.wait_status(REC, at_least("held", 40), alive=(rec1, drv))      # 2 s of chunks recorded
    rec1.send_signal(signal.SIGKILL)
    rec1.wait(10)
    after_kill = seen.mark()
    rec2 = watch(node("nodes.recorder", ros_env, campaign="fault", bags_dir=str(bags))).proc
    # the new recorder has the driver's last chunk (live, or from the transient-local history)
    seen.wait_status(REC, at_least("last_sequence", published - 1), after=after_kill, alive=(rec2,))
    drv.wait(60)
    _, err = stop(rec2)
    stop(rec1)
    stop(diag)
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
    # the file the SIGKILL cut was rewritten when the recorder resumed: every reader opens the bag with no
    # manual step (issue 23 item 3), rosbags and the mcap library alike; the cut original is kept
    assert md["custom_data"]["recovered_by"] == "railvib recorder" and list(bag.glob("*.mcap.damaged"))
    from mcap.reader import make_reader
    from rosbags.highlevel import AnyReader
    n_mcap = 0
    for f in md["relative_file_paths"]:
        with open(bag / f, "rb") as fh:
            n_mcap += sum(1 for _ in make_reader(fh).iter_messages())
    with AnyReader([bag]) as r:
        n_rosbags = sum(1 for _ in r.messages())
    assert n_rosbags == n_mcap == md["message_count"] and n_mcap >= len(seqs)


def test_driver_restart_loss_counted_by_the_bag_and_the_comparator(ros_env, tmp_path):
    bags = tmp_path / "bags"
    # the first run is long (the comparator subscribes volatile: on a loaded machine it may match the
    # driver seconds after its start), and is killed as soon as both have 1 s of it; the new run's
    # clock starts at 42 s, so the gap is longer than 100 chunks wherever the first run stopped
    first = record_file(tmp_path, "a", 40.0)
    second = record_file(tmp_path, "b", 4.0, t_offset=42.0)
    diag, seen = echo_to_file(ros_env, tmp_path / "diag.jsonl", "/diagnostics")
    rec = node("nodes.recorder", ros_env, campaign="drv", bags_dir=str(bags))
    comp = node("nodes.comparator", ros_env)
    seen.wait_status("railvib recorder", alive=(rec, diag))             # both up and spinning:
    seen.wait_status("railvib comparator", alive=(comp, diag))          # they subscribe within 1 s
    d1 = node("nodes.sensor_driver", ros_env, sensors_file=str(first))
    # the first run reached both (1 s of chunks), then its driver dies
    seen.wait_status(COMP, at_least("chunks", 20), alive=(comp, d1))
    seen.wait_status(REC, at_least("held", 20), alive=(rec, d1))
    d1.send_signal(signal.SIGKILL)
    d1.wait(10)
    # the chunks of the first run the comparator got: its count once nothing came for 1 s
    quiet = lambda _l, _m, v: float(v["silent_s"]) >= 1.0     # noqa: E731
    got1 = int(seen.wait_status(COMP, quiet, after=seen.mark(), alive=(comp,))[2]["chunks"])
    d2 = node("nodes.sensor_driver", ros_env, sensors_file=str(second))
    d2.wait(60)
    # both saw the restart, the recorder has the second run's last chunk, the comparator is quiet again
    last = seen.wait_status(COMP, lambda lv, m, v: at_least("restarts", 1)(lv, m, v) and quiet(lv, m, v),
                            after=seen.mark(), alive=(comp,))[2]
    seen.wait_status(REC, lambda lv, m, v: at_least("restarts", 1)(lv, m, v) and
                     at_least("last_sequence", math.ceil(4.0 * FS / N) - 1)(lv, m, v), alive=(rec,))
    stop(comp)
    stop(rec)
    stop(diag)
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
    # the comparator saw the same restart and counted the same loss — plus the chunks of the new run
    # it never received: it subscribes volatile, so the new run's first chunks published before it
    # matched the new driver (about 1 s, longer on a loaded machine) reach the bag (transient local)
    # but not the comparator, which counts them with the gap
    missed2 = len(b) - (int(last["chunks"]) - got1)
    assert int(last["lost_in_transport"]) == 0 and 0 <= missed2 < len(b), (last, got1)
    assert lost <= int(last["lost_across_restarts"]) <= lost + missed2 and int(last["restarts"]) == 1, (last, missed2)


def test_full_disk_at_start_raises_one_alarm_keeps_retrying_and_counts_the_drops(ros_env, tmp_path):
    with tmpfs(tmp_path / "disk") as disk:
        fill(disk)
        bags = disk / "bags"
        (disk / "bags").mkdir(exist_ok=True)
        alarms, seen = echo_to_file(ros_env, tmp_path / "echo.jsonl", "/railvib/alarms", "/diagnostics")
        rec = node("nodes.recorder", ros_env, campaign="full", bags_dir=str(bags), retry_period_s=1.0)
        sens = record_file(tmp_path, "rec", 5.0)
        seen.wait_status("railvib recorder", alive=(rec, alarms))            # up (and not recording)
        drv = node("nodes.sensor_driver", ros_env, sensors_file=str(sens))
        drv.wait(60)
        # every chunk the driver published reached the recorder, which dropped it
        seen.wait_status("railvib recorder", at_least("dropped_by_recorder", math.ceil(5.0 * FS / N) - 1),
                         alive=(rec,))
        assert rec.poll() is None, "the recorder must keep running"
        _, err = stop(rec)
        stop(alarms)
        recs = seen.read()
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
        published = math.ceil(8.0 * FS / N)
        diag, seen = echo_to_file(ros_env, tmp_path / "diag.jsonl", "/diagnostics")
        rec = watch(node("nodes.recorder", ros_env, campaign="fill", bags_dir=str(bags), retry_period_s=1.0,
                         topics="[/railvib/sensors/geo1]")).proc
        sens = record_file(tmp_path, "rec", 8.0)
        rec.output.wait_line("recording to ")                                # its bag is open
        drv = node("nodes.sensor_driver", ros_env, sensors_file=str(sens))
        # the disk fills once the files hold chunks (read back independently), well before the end
        wait_for(lambda: len(bag_chunks(next((bags / "fill").iterdir()), "/railvib/sensors/geo1")) >= 20,
                 what="20 chunks in the bag's files", alive=(rec, drv))
        fill(disk)
        drv.wait(60)
        # every chunk published is accounted for: written before, or dropped since
        seen.wait_status(REC, lambda _l, _m, v: int(v["held"]) + int(v["dropped_by_recorder"]) >= published,
                         alive=(rec,))
        _, err = stop(rec)
        stop(diag)
        bag = next((bags / "fill").iterdir())
        chunks = bag_chunks(bag, "/railvib/sensors/geo1")
        info = bag_info(bag)
        c = info.completeness["/railvib/sensors/geo1"]
        assert c["held"] == len({(r, s) for r, s, _, _ in chunks}) and c["held"] < published
        assert c["dropped_by_recorder"] > 0 and c["lost_in_transport"] == 0, c
        assert c["held"] + c["dropped_by_recorder"] == c["expected"] == published
        assert "not recording: ENOSPC" in err
