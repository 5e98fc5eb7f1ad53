"""Bag integrity without DDS: completeness from what the files hold (cut files, driver restarts, the
recorder's drops), recover (healthy bags untouched, no valid data, full disk), the writer on a full
disk. Counts are checked against the mcap library's own stream reader."""
import contextlib
import json
import os
import subprocess
import sys

import numpy as np
import pytest
import yaml

from railvib.io.bag_writer import BagWriter
from railvib.io.bags import bag_info, recover
from railvib.monitoring.continuity import StreamContinuity
from tests.conftest import ROOT

TOPIC = "/railvib/sensors/g1"
TYPE = "railvib_msgs/msg/VibrationChunk"
FS, N = 1024.0, 51


def _chunk_codec():
    from rosbags.typesys import Stores, get_typestore, get_types_from_msg
    from railvib.io.msg_schema import message_definition_text
    ts = get_typestore(Stores.ROS2_JAZZY)
    ts.register(get_types_from_msg(message_definition_text(TYPE), TYPE))
    return ts


TS = _chunk_codec()


def chunk_bytes(run_id, seq, t0, noise=False):
    Chunk, Header, Time = (TS.types[k] for k in (TYPE, "std_msgs/msg/Header", "builtin_interfaces/msg/Time"))
    sec = int(t0)
    samples = (np.random.default_rng(seq).standard_normal(N) if noise else np.zeros(N)).astype(np.float32)
    m = Chunk(header=Header(stamp=Time(sec=sec, nanosec=int(round((t0 - sec) * 1e9))), frame_id="foundation"),
              sensor_id="g1", kind=0, quantity="velocity", unit="m/s", axes=["z"], sample_rate=FS, sequence=seq,
              run_id=run_id, samples_per_axis=N, samples=samples, flags=0, gap_samples=0)
    return TS.serialize_cdr(m, TYPE)


def record(bag, runs, sync_every=20, noise=False, chunk_kb=64):
    """A bag as the recorder writes it: chunks of runs [(run_id, n, t_first)], the recorder's record
    (its continuity state) at every sync. Returns the number of chunks written."""
    w = BagWriter(bag, chunk_bytes=chunk_kb << 10)
    w.add_topic(TOPIC, TYPE, [])
    cont = StreamContinuity()
    k = 0
    for run_id, n, t_first in runs:
        for seq in range(n):
            t0 = t_first + seq * N / FS
            w.write(TOPIC, chunk_bytes(run_id, seq, t0, noise), int(t0 * 1e9))
            cont.add(run_id, seq, t0, N, FS)
            k += 1
            if k % sync_every == 0:
                w.completeness = {TOPIC: {"state": cont.state()}, "_recorder": {"dropped_by_recorder": 0}}
                w.sync()
    w.completeness = {TOPIC: {"state": cont.state()}, "_recorder": {"dropped_by_recorder": 0}}
    w.close()
    return k


def mcap_count(bag, topic=TOPIC):
    """Independent count: the mcap library's stream reader, up to the damage."""
    from mcap.records import Channel, Message
    from mcap.stream_reader import StreamReader
    n = 0
    for f in sorted(bag.glob("*.mcap")):
        chans = {}
        with open(f, "rb") as fh:
            try:
                for r in StreamReader(fh).records:
                    if isinstance(r, Channel):
                        chans[r.id] = r.topic
                    elif isinstance(r, Message) and chans.get(r.channel_id) == topic:
                        n += 1
            except Exception:
                pass
    return n


def cut(f, frac=0.6):
    data = f.read_bytes()
    f.write_bytes(data[: int(len(data) * frac)])


def cli(*args):
    return subprocess.run([sys.executable, "-m", "railvib.cli", "bag", *map(str, args)], capture_output=True,
                          text=True, cwd=ROOT)


def test_a_cut_file_says_what_the_files_hold_before_and_after_recover(tmp_path):
    bag = tmp_path / "b"
    assert record(bag, [(7, 322, 100.0)], noise=True, chunk_kb=8) == 322
    f = next(bag.glob("*.mcap"))
    cut(f)
    held = mcap_count(bag)
    assert 0 < held < 322
    c = bag_info(bag).completeness[TOPIC]
    assert (c["held"], c["expected"], c["missing_from_files"], c["lost_in_transport"]) == (held, 322, 322 - held, 0)
    assert c["completeness"] == held / 322
    out = cli("info", bag)
    assert f"{100 * held / 322:.3f} % ({held} of 322 chunks" in out.stdout and "missing from the files" in out.stdout
    rep = recover(bag)
    assert not rep["healthy"] and rep["messages"] >= held and (bag / (f.name + ".damaged")).exists()
    info = bag_info(bag)
    c = info.completeness[TOPIC]
    assert (c["held"], c["expected"]) == (held, 322) and mcap_count(bag) == held
    assert not [p for p in info.problems if "railvib bag recover" in p]          # no damaged file left
    assert any(f"{322 - held} chunks the recorder wrote are not in the files" in p for p in info.problems)
    from rosbags.rosbag2 import Reader
    with Reader(bag) as r:   # an independent reader opens the recovered bag through metadata.yaml
        assert sum(1 for c_, _, _ in r.messages() if c_.topic == TOPIC) == held


def test_a_driver_restart_in_the_files_counts_the_chunks_lost_while_it_was_down(tmp_path):
    bag = tmp_path / "b"
    # run 1: 200 chunks from 100 s (ends 109.961 s); run 2 starts 1.9 s later, sequence 0 again
    end1 = 100.0 + 200 * N / FS
    record(bag, [(11, 200, 100.0), (22, 100, end1 + 1.9)])
    c = bag_info(bag).completeness[TOPIC]
    lost = int(np.ceil(round(1.9 * FS) / N))
    assert (c["restarts"], c["lost_across_restarts"], c["duplicates"], c["held"]) == (1, lost, 0, 300)
    assert c["expected"] == 300 + lost and c["completeness"] == 300 / (300 + lost)
    assert "1 driver restart(s)" in cli("info", bag).stdout


def test_recover_leaves_a_healthy_bag_untouched(tmp_path):
    bag = tmp_path / "b"
    record(bag, [(1, 50, 10.0)])
    before = {p.name: (p.stat().st_mtime_ns, p.read_bytes()) for p in bag.iterdir()}
    out = cli("recover", bag)
    assert out.returncode == 0 and "healthy" in out.stdout and "nothing changed" in out.stdout
    assert {p.name: (p.stat().st_mtime_ns, p.read_bytes()) for p in bag.iterdir()} == before


def test_recover_fails_on_files_with_no_valid_mcap_data(tmp_path):
    bag = tmp_path / "junk"
    bag.mkdir()
    (bag / "junk_0.mcap").write_bytes(os.urandom(5000))
    out = cli("recover", bag)
    assert out.returncode == 2 and "no valid MCAP data" in out.stderr and len(out.stderr.splitlines()) == 1
    assert "Traceback" not in out.stderr
    assert sorted(p.name for p in bag.iterdir()) == ["junk_0.mcap"]       # nothing renamed, no .recover/
    # a stale .recover/ of an interrupted recovery does not block the next one
    bag2 = tmp_path / "b"
    record(bag2, [(1, 100, 10.0)], noise=True, chunk_kb=4)
    cut(next(bag2.glob("*.mcap")))
    (bag2 / ".recover").mkdir()
    (bag2 / ".recover" / "x").write_text("debris")
    assert recover(bag2)["messages"] > 0 and not (bag2 / ".recover").exists()


@contextlib.contextmanager
def tmpfs(path, size="2m"):
    path.mkdir()
    r = subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(path)], capture_output=True,
                       text=True)
    if r.returncode:
        pytest.skip(f"mounting a {size} tmpfs is not permitted here ({r.stderr.strip()})")
    try:
        yield path
    finally:
        subprocess.run(["umount", "-l", str(path)], capture_output=True)


def fill(disk):
    """Fill the disk; returns the filler file."""
    filler = disk / "filler"
    with open(filler, "wb") as fh:
        try:
            while True:
                fh.write(b"\0" * 65536)
                fh.flush()
        except OSError:
            pass
    return filler


def test_recover_on_a_full_disk_says_how_much_space_it_needs_and_leaves_no_debris(tmp_path):
    with tmpfs(tmp_path / "disk") as disk:
        bag = disk / "b"
        record(bag, [(1, 400, 10.0)], noise=True, chunk_kb=16)   # ~ 0.9 MB of incompressible samples
        f = next(bag.glob("*.mcap"))
        cut(f, 0.7)
        held = mcap_count(bag)
        filler = fill(disk)
        before = sorted(p.name for p in bag.iterdir())
        out = cli("recover", bag)
        assert out.returncode == 2 and "needs about" in out.stderr and "MB free" in out.stderr, out.stderr
        assert sorted(p.name for p in bag.iterdir()) == before
        filler.unlink()
        out = cli("recover", bag)
        assert out.returncode == 0, out.stderr
        assert mcap_count(bag) == held and not (bag / ".recover").exists()


def test_writer_on_a_full_disk_keeps_what_was_synced_and_writes_what_it_lost(tmp_path):
    with tmpfs(tmp_path / "disk") as disk:
        w = BagWriter(disk / "b", chunk_bytes=1 << 20)
        w.add_topic(TOPIC, TYPE, [])
        for seq in range(40):
            w.write(TOPIC, chunk_bytes(1, seq, seq * N / FS, True), seq, key=seq)
        w.sync()
        fill(disk)
        for seq in range(40, 100):        # ~ 18 kB in the open chunk: more than the full disk takes
            w.write(TOPIC, chunk_bytes(1, seq, seq * N / FS, True), seq, key=seq)
        with pytest.raises(OSError):
            w.sync()
        assert w.failed is not None and w.lost_keys == list(range(40, 100))
        with pytest.raises(OSError):
            w.write(TOPIC, b"", 0)
        w.completeness = {"_recorder": {"dropped_by_recorder": 1234}}
        w.sync()                          # only metadata.yaml, in the space of the reserve
        md = yaml.safe_load((disk / "b" / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
        assert json.loads(md["custom_data"]["railvib_completeness"])["_recorder"]["dropped_by_recorder"] == 1234
        held = mcap_count(disk / "b")
        assert md["message_count"] == held == 40
        with pytest.raises(OSError):
            w.reopen()                    # less than 4 × the reserve free: not yet
        w.close()
