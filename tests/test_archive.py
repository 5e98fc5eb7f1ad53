"""railvib analyze over many bags (railvib/archive.py): processes and a Dask cluster give the
reports of the bags analysed one by one; campaign folders; bad inputs."""
import json
import os
import pathlib
import sys

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "bench"))

from railvib import archive  # noqa: E402
from railvib.cli.analyze import main as analyze_main  # noqa: E402
from railvib.evaluation import EvaluationSettings  # noqa: E402


@pytest.fixture(scope="module")
def bags_dir(tmp_path_factory):
    """bags_dir/<campaign>/<stamp>/ as the recorder lays it out: two campaigns, three bags
    (12 channels at 2048 Hz, 18 s and 24 s, different noise)."""
    from replay import write_bag
    root = tmp_path_factory.mktemp("bags")
    for camp, stamp, minutes, seed in (("east", "2026_01_01-00_00_00", 0.3, 1), ("east", "2026_01_01-01_00_00", 0.4, 2),
                                       ("west", "2026_01_01-00_00_00", 0.3, 3)):
        write_bag(str(root / camp / stamp), minutes, seed=seed)
    return root


def _canon(rep):
    return json.dumps(rep, sort_keys=True, default=str)


def test_campaign_folders_are_found_in_order(bags_dir):
    bags = archive.find_archive_bags([bags_dir])
    assert [b.relative_to(bags_dir).as_posix() for b in bags] == [
        "east/2026_01_01-00_00_00", "east/2026_01_01-01_00_00", "west/2026_01_01-00_00_00"]
    # one campaign, then the same bag again: each bag once, in input order
    again = archive.find_archive_bags([bags_dir / "west", bags_dir / "east", bags_dir / "west" / "2026_01_01-00_00_00"])
    assert [b.parent.name for b in again] == ["west", "east", "east"]


def test_processes_and_dask_equal_one_by_one(bags_dir):
    from dask.distributed import Client, LocalCluster
    bags = archive.find_archive_bags([bags_dir])
    settings = EvaluationSettings()
    serial = [archive._one(str(b), settings, None) for b in bags]
    assert _canon(serial[1]) != _canon(serial[0])
    assert all(r["alarms"] for r in serial)  # the bursts exceed: reports with alarms to compare
    par = archive.analyze_bags(bags, settings, workers=2, progress=None)
    assert [_canon(r) for r in par] == [_canon(r) for r in serial]
    # worker processes of one thread each (alarm episodes are numbered per process)
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster, \
            Client(cluster) as client:
        dask_reps = archive.analyze_bags(bags, settings, scheduler=client, progress=None)
        # the same through the scheduler's address, as --scheduler tcp://HOST:PORT does
        by_addr = archive.analyze_bags(bags[:1], settings, scheduler=cluster.scheduler_address, progress=None)
    assert [_canon(r) for r in dask_reps] == [_canon(r) for r in serial]
    assert _canon(by_addr[0]) == _canon(serial[0])


def test_cli_folder_json_matches_single_bag_runs(bags_dir, capsys):
    assert analyze_main([str(bags_dir / "east"), "--json", "--workers", "2"]) == 0
    many = json.loads(capsys.readouterr().out)
    assert many["n_bags"] == 2
    for rep, stamp in zip(many["bags"], ("2026_01_01-00_00_00", "2026_01_01-01_00_00")):
        assert analyze_main([str(bags_dir / "east" / stamp), "--json"]) == 0
        one = json.loads(capsys.readouterr().out)
        assert _canon(rep) == _canon(one)


@pytest.mark.parametrize("argv, message", [
    (["{empty}"], "no bag in this folder"),
    (["{bags}", "--scheduler", "localhost:8786"], "expected a Dask scheduler address tcp://HOST:PORT"),
    (["{bags}", "--scheduler", "tcp://127.0.0.1:9"], "no Dask scheduler answers there"),
    (["{bags}", "--plot", "x.png"], "--plot apply to"),
    (["{bags}", "--workers", "2", "--ppv-highpass-hz", "1"], "apply to one record or bag, not to many bags"),
    (["{bags}", "--workers", "0"], "--workers"),
])
def test_bad_inputs_one_line_exit_2(bags_dir, tmp_path, capsys, argv, message):
    (tmp_path / "empty").mkdir()
    argv = [a.format(empty=tmp_path / "empty", bags=bags_dir) for a in argv]
    assert analyze_main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[-1] and "Traceback" not in "".join(err)


def test_many_bags_mode_only_when_asked(bags_dir):
    one = str(bags_dir / "east" / "2026_01_01-00_00_00")
    assert not archive.many_bags_requested([one, "--json"])
    assert archive.many_bags_requested([str(bags_dir)])
    assert archive.many_bags_requested([one, "--workers", "2"])
    assert archive.many_bags_requested([one, str(bags_dir / "west" / "2026_01_01-00_00_00")])
    assert not archive.many_bags_requested([os.devnull])
