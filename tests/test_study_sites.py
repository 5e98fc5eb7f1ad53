"""``railvib study`` over several sites: the forces of each passage are simulated once and shared;
every site's rows equal those of a study of that site alone, in processes and on a Dask cluster."""
import json
import shutil

import pytest

from railvib.config import config_path
from railvib.prediction.site import load_site
from railvib.cli.study import main
from railvib.prediction.study import Case, run_study

SITES = ["seed001_like", "line4_j12_joint", "line4_w7_weld"]
CASES = [Case("t2006", "ballasted", "step_up", h * 1e-3, 5e-3, v / 3.6) for h in (1.0, 2.0) for v in (20.0, 50.0)]


@pytest.fixture(scope="module")
def mobilities():
    return {name: load_site(config_path("sites", name)).prediction_mobility for name in SITES}


@pytest.fixture(scope="module")
def alone(mobilities):
    """Each site's study on its own, in this process: {site: rows}."""
    return {name: run_study(CASES, mob, workers=1, progress=None) for name, mob in mobilities.items()}


def _strip(rows):
    return [{k: v for k, v in r.items() if k != "site"} for r in rows]


def test_shared_forces_equal_each_site_alone(mobilities, alone):
    rows = run_study(CASES, mobilities, workers=2, progress=None)
    n_receivers = sum(len(m.receivers) for m in mobilities.values())
    assert len(rows) == len(CASES) * n_receivers
    assert [r["site"] for r in rows] == [s for s in SITES for _ in range(len(CASES) * len(mobilities[s].receivers))]
    for name in SITES:
        assert _strip([r for r in rows if r["site"] == name]) == alone[name]  # exactly: the same arithmetic


def test_dask_local_cluster_equals_local_run(mobilities, alone):
    from dask.distributed import Client, LocalCluster
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=False, dashboard_address=None) as cluster, \
            Client(cluster) as client:
        rows = run_study(CASES, mobilities, scheduler=client, progress=None)
        one = run_study(CASES[:1], mobilities["line4_w7_weld"], scheduler=cluster.scheduler_address, progress=None)
    for name in SITES:
        assert _strip([r for r in rows if r["site"] == name]) == alone[name]
    assert one == [r for r in alone["line4_w7_weld"] if r["speed_kmh"] == 20.0 and r["height_mm"] == 1.0]


def test_cli_comma_list_and_folder(tmp_path, capsys, alone):
    argv = ["--speeds", "20,50", "--heights", "1,2", "--json", "--workers", "2", "--no-interval"]
    assert main(["--site", ",".join(SITES[1:]), *argv]) == 0
    doc = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert {r["site"] for r in doc["rows"]} == set(SITES[1:])
    for name in SITES[1:]:
        got = [{k: r[k] for k in ("speed_kmh", "height_mm", "receiver", "ppv_mm_s")} for r in doc["rows"]
               if r["site"] == name]
        want = [{k: r[k] for k in ("speed_kmh", "height_mm", "receiver", "ppv_mm_s")} for r in alone[name]]
        assert got == want
    folder = tmp_path / "sites"
    folder.mkdir()
    for name in SITES[1:]:
        src = config_path("sites", name)
        shutil.copy(src, folder)
        shutil.copy(str(src).replace(".yaml", "_mobility.npz"), folder)
    out = tmp_path / "out"
    assert main(["--site", str(folder), *argv, "--out", str(out)]) == 0
    doc2 = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert doc2["rows"] == doc["rows"]
    for name in SITES[1:]:
        assert (out / name / "study.csv").is_file() and (out / name / "table.csv").is_file()


def test_bad_sites_are_one_line_errors(tmp_path, capsys):
    empty = tmp_path / "empty"
    empty.mkdir()
    twice = tmp_path / "twice"
    twice.mkdir()
    src = config_path("sites", "line4_w7_weld")
    shutil.copy(src, twice / "a.yaml")
    shutil.copy(src, twice / "b.yaml")
    shutil.copy(str(src).replace(".yaml", "_mobility.npz"), twice)
    for argv, needle in ((["--site", str(empty)], "the folder has no site files"),
                         (["--site", "seed001_like,,line4_w7_weld"], "an empty name in the comma list"),
                         (["--site", "seed001_like,no_such_site"], "no_such_site"),
                         (["--site", str(twice)], "are both site 'line4_w7_weld'"),
                         (["--speeds", "20", "--scheduler", "nowhere:1"], "expected a Dask scheduler address")):
        assert main(argv) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and needle in err[0], (argv, err)
