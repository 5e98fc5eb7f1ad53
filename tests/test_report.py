"""railvib report: a bag recorded by the real nodes over DDS (the simulated world through the sensor
driver, the comparator, the simulator publishing each detected passage's /railvib/forces, the recorder), its report read back and checked against ``railvib analyze
--json`` and the mcap library; rendered in headless Chromium (every image loads, no request leaves the
file, every section's screenshot is non-blank); the PDF; a folder of bags; every bad input."""
import json
import re
import shutil
import subprocess
import sys
import time
from html.parser import HTMLParser

import numpy as np
import pytest
import yaml

from railvib.report.html import SECTIONS
from tests.conftest import ROOT, stop
from tests.helpers.chromium import Browser, chromium_path
from tests.helpers.waits import echo_to_file, wait_for, watch

WORLD_S = 20.0     # world time recorded: the world's first tram passes at about 8 s
SITE = ROOT / "config" / "sites" / "seed001_like.yaml"   # receivers track_edge/z, foundation/z, ... of the sensors
_CACHE = {}


def node(module, env, **params):
    args = [sys.executable, "-m", module, "--ros-args"]
    for k, v in params.items():
        args += ["-p", f"{k}:={v}"]
    return subprocess.Popen(args, env=env, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def recorded_bag(env, tmp_path_factory):
    """A campaign's bag (recorded once per test session): the world's sensors file with its backend
    limited to WORLD_S of real-time world, the comparator, the simulator (forces of every detected
    passage on /railvib/forces) and the recorder over DDS."""
    if "bag" in _CACHE:
        return _CACHE["bag"], _CACHE["sensors"]
    d = tmp_path_factory.mktemp("report_bag")
    text = (ROOT / "config" / "sensors" / "world_tram_line.yaml").read_text()
    old = "backend: {type: sim, world: config/worlds/tram_line_seed.yaml, seed: 1, pace: realtime}"
    assert old in text, "config/sensors/world_tram_line.yaml: its backend line changed"
    text = text.replace(old, f"backend: {{type: sim, world: {ROOT / 'config/worlds/tram_line_seed.yaml'}, seed: 1, "
                             f"pace: realtime, duration_s: {WORLD_S:g}, epoch_s: {time.time():.3f}}}")
    sensors = d / "sensors.yaml"
    sensors.write_text(text)
    diag, seen = echo_to_file(env, d / "diag.jsonl", "/diagnostics")
    forces_proc, forces = echo_to_file(env, d / "forces.jsonl", "/railvib/forces")
    recorder = watch(node("nodes.recorder", env, campaign="rtest", bags_dir=str(d / "bags"))).proc
    comp = node("nodes.comparator", env, campaign="rtest")
    sim = node("nodes.simulator", env)
    for name in ("railvib recorder", "railvib comparator"):   # up and spinning: they subscribe to the
        seen.wait_status(name)                                 # sensor topics within 1 s of their appearing
    recorder.output.wait_line("recording /railvib/forces ")    # the simulator is up: its topic is recorded
    drv = node("nodes.sensor_driver", env, sensors_file=str(sensors))
    drv.wait(WORLD_S + 60)
    mark = seen.mark()
    # the comparator judged every chunk (nothing for 1 s), the simulator answered the passage
    wait_for(lambda: (lambda st: st and all(float(v["silent_s"]) >= 1.0 for _l, _m, v in st))(
        [seen.statuses(n, mark)[-1] for n in {s["name"] for m in seen.messages("/diagnostics", mark)
                                              for s in m["status"]} if n.startswith("railvib comparator: sensor ")]),
        what="the comparator's last chunk")
    forces.wait_messages("/railvib/forces", 1)
    # the recorder has the last chunks: its count of each sensor stays the same for 1 s
    mark = seen.mark()
    names = {s["name"] for m in seen.messages("/diagnostics") for s in m["status"]
             if s["name"].startswith("railvib recorder: /railvib/sensors/")}
    wait_for(lambda: names and all((lambda st: len(st) >= 2 and st[-1][2]["held"] == st[-2][2]["held"])(
        seen.statuses(n, mark)) for n in names), what="the recorder's last chunks")
    stop(recorder)
    stop(sim)
    stop(comp)
    stop(forces_proc)
    stop(diag)
    assert drv.returncode == 0, drv.stderr.read()
    bag = next((d / "bags" / "rtest").iterdir())
    _CACHE["bag"], _CACHE["sensors"] = bag, sensors
    return bag, sensors


def railvib(*args, env=None):
    return subprocess.run([sys.executable, "-m", "railvib.cli", *map(str, args)], capture_output=True, text=True,
                          cwd=ROOT, env=env, timeout=300)


class Values(HTMLParser):
    """Every ``data-value`` cell with the data- attributes of its row, and every src/href."""

    def __init__(self):
        super().__init__()
        self.row, self.cells, self.links, self.sections, self.scripts = {}, [], [], [], 0
        self.tops = {}

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        if tag in ("tr", "figure"):
            self.row = {k: v for k, v in a.items() if k.startswith("data-")}
        if tag == "section":
            self.sections.append(a.get("id"))
        if tag == "script":
            self.scripts += 1
        for k in ("src", "href"):
            if k in a:
                self.links.append(a[k])
        if "data-key" in a and "data-value" in a:
            cell = {**self.row, "key": a["data-key"], "value": json.loads(a["data-value"]),
                    "section": self.sections[-1] if self.sections else None}
            self.cells.append(cell)

    def get(self, section, key, **row):
        return [c["value"] for c in self.cells if c["section"] == section and c["key"] == key
                and all(c.get(f"data-{k.replace('_', '-')}") == v for k, v in row.items())]


def mcap_counts(bag):
    """Messages per topic, read with the mcap library (independent of railvib's reader)."""
    from mcap.reader import make_reader
    counts = {}
    for f in sorted(bag.glob("*.mcap")):
        with open(f, "rb") as fh:
            for _s, ch, _m in make_reader(fh).iter_messages():
                counts[ch.topic] = counts.get(ch.topic, 0) + 1
    return counts


def railvib_many(**commands):
    """Several railvib commands at once (independent processes): {name: CompletedProcess}."""
    procs = {k: subprocess.Popen([sys.executable, "-m", "railvib.cli", *map(str, args)], stdout=subprocess.PIPE,
                                 stderr=subprocess.PIPE, text=True, cwd=ROOT) for k, args in commands.items()}
    out = {}
    for k, p in procs.items():
        so, se = p.communicate(timeout=300)
        out[k] = subprocess.CompletedProcess(p.args, p.returncode, so, se)
    return out


def report(ros_env, tmp_path_factory):
    """The report of the recorded bag (HTML, and the PDF if Chromium is here) and the bag's
    ``analyze --json`` (day, night, with the site), made once."""
    bag, sensors = recorded_bag(ros_env, tmp_path_factory)
    if "html" not in _CACHE:
        out = tmp_path_factory.mktemp("report")
        pdf = ["--pdf", out / "report.pdf"] if chromium_path() else []
        r = railvib_many(report=["report", bag, "--out", out / "report.html", "--worst", 2, "--site", SITE,
                                 "--samples", 16, *pdf],
                         day=["analyze", bag, "--json"], night=["analyze", bag, "--period", "night", "--json"],
                         site=["analyze", bag, "--site", SITE, "--json"])
        assert all(x.returncode == 0 for x in r.values()), {k: x.stderr[-2000:] for k, x in r.items() if x.returncode}
        _CACHE.update(html=out / "report.html", pdf=out / "report.pdf" if pdf else None, stderr=r["report"].stderr,
                      **{k: json.loads(r[k].stdout) for k in ("day", "night", "site")})
    return bag, sensors, _CACHE["html"]


def test_report_numbers_equal_analyze_json_and_the_files(ros_env, tmp_path_factory):
    bag, sensors, html_path = report(ros_env, tmp_path_factory)
    assert "report: 4/4 steps" in _CACHE["stderr"]   # the progress line: bag info, 2 periods, the chunk scan
    text = html_path.read_text()
    v = Values()
    v.feed(text)
    # self-contained: every src/href is inline data or an anchor in the page, no script
    assert v.links and all(x.startswith(("data:", "#")) for x in v.links), [x[:60] for x in v.links
                                                                              if not x.startswith(("data:", "#"))]
    assert v.scripts == 0 and not re.search(r"""(src|href)\s*=\s*["']?\s*(https?:|//)""", text, re.I)
    assert v.sections == [a for a, _ in SECTIONS]
    day = _CACHE["day"]
    night = _CACHE["night"]
    assert len(day["passages"]) >= 1                             # the world's tram at ~8 s
    assert v.get("passages", "passage_count") == [len(day["passages"])]
    ids = sorted({c["data-passage-id"] for c in v.cells if c["section"] == "passages" and "data-passage-id" in c})
    assert ids == sorted(p["passage_id"] for p in day["passages"])
    assert set(day["channels"]) == {c["data-channel"] for c in v.cells if c["section"] == "din4150-3"}
    for name, c in day["channels"].items():
        assert v.get("din4150-3", "ppv_mm_s", channel=name) == [c["ppv_mm_s"]]
        assert v.get("din4150-3", "dominant_frequency_hz", channel=name) == [c["dominant_frequency_hz"]]
        assert v.get("din4150-3", "din4150_3_verdict", channel=name) == [c["din4150_3"]["verdict"]]
        for period, rep in (("day", day), ("night", night)):
            cp = rep["channels"][name]
            assert v.get("din4150-2", "kb_fmax", channel=name, period=period) == [cp["kb_fmax"]]
            assert v.get("din4150-2", "kb_ftr", channel=name, period=period) == [cp["din4150_2"]["kb_ftr"]]
            assert v.get("din4150-2", "din4150_2_verdict", channel=name, period=period) == [cp["din4150_2"]["verdict"]]
    for p in day["passages"]:
        for sid, axis, ppv, kb in p["sensors"]:
            row = dict(passage_id=p["passage_id"], channel=f"{sid}/{axis}")
            assert v.get("passages", "ppv_mm_s", **row) == [ppv * 1e3]
            assert v.get("passages", "kb_fmax", **row) == [kb]
    # completeness: the chunks held per sensor topic are the messages the mcap library counts
    counts = mcap_counts(bag)
    ids_cfg = [s["id"] for s in yaml.safe_load(sensors.read_text())["sensors"]]
    for sid in ids_cfg:
        topic = f"/railvib/sensors/{sid}"
        assert v.get("completeness", "held", topic=topic) == [counts[topic]]
        assert v.get("completeness", "completeness", topic=topic) == [1.0]
    assert sorted({c["data-sensor"] for c in v.cells if c["section"] == "instruments"}) == sorted(ids_cfg)
    assert v.get("campaign", "bags") == [1]
    if _CACHE["pdf"] is not None:
        data = _CACHE["pdf"].read_bytes()
        pages = len(re.findall(rb"/Type\s*/Page(?!s)", data))
        assert data[:4] == b"%PDF" and pages >= len(SECTIONS)   # every section starts a page (report.css)


def test_report_in_headless_chromium(ros_env, tmp_path_factory, tmp_path):
    if not chromium_path():
        pytest.skip("headless Chromium is not installed (Debian package chromium; .ci/run installs it)")
    bag, sensors, html_path = report(ros_env, tmp_path_factory)
    n_sensors = len(yaml.safe_load(sensors.read_text())["sensors"])
    with Browser() as b:
        b.load(html_path.resolve().as_uri())
        widths = b.evaluate("Array.from(document.images).map(i => i.complete ? i.naturalWidth : 0)")
        boxes = b.evaluate("Array.from(document.querySelectorAll('section')).map(s => {const r = "
                           "s.getBoundingClientRect(); return [s.id, r.x, r.y + window.scrollY, r.width, r.height];})")
        shots = {sid: b.screenshot(x, y, w, min(h, 4000)) for sid, x, y, w, h in boxes}
        urls = b.requested_urls()
    # one DIN 4150-3 chart per sensor and, for each of the worst passages shown, one figure per sensor
    # and one predicted history per receiver analyze --site compared
    worst = min(2, len(_CACHE["day"]["passages"]))
    n_pred = len(predicted_pairs(html_path.read_text()))
    assert len(widths) == n_sensors * (1 + worst) + n_pred and all(w > 0 for w in widths), widths
    assert urls and all(u.startswith(("file://", "data:")) for u in urls), [u[:60] for u in urls]
    from matplotlib.image import imread
    import io
    assert [s for s, *_ in boxes] == [a for a, _ in SECTIONS]
    for sid, png in shots.items():
        (tmp_path / f"section_{sid}.png").write_bytes(png)      # test artefacts
        img = imread(io.BytesIO(png))
        colours = np.unique(img.reshape(-1, img.shape[-1]), axis=0)
        assert img.shape[0] > 20 and len(colours) > 2, (sid, img.shape, len(colours))


def worst_ids(html_text) -> list:
    return re.findall(r'<div class="passage" data-passage-id="([^"]+)"', html_text)


def predicted_pairs(html_text) -> list:
    return re.findall(r'<figure class="predicted" data-passage-id="([^"]+)" data-channel="([^"]+)"><img ', html_text)


def test_report_with_site_draws_the_predicted_history_of_analyze_site(ros_env, tmp_path_factory):
    bag, _sensors, html_path = report(ros_env, tmp_path_factory)
    text = html_path.read_text()
    counts = mcap_counts(bag)
    assert counts.get("/railvib/forces", 0) >= 1, counts       # the simulator's forces were recorded
    comp = {c["passage_id"]: c for c in _CACHE["site"]["comparison"]["passages"]}
    worst = worst_ids(text)
    assert len(worst) == min(2, len(_CACHE["day"]["passages"]))
    assert any(pid in comp for pid in worst)
    # one predicted history per (worst passage, receiver analyze --site compared), nothing else
    expected = [(pid, r["receiver"]) for pid in worst if pid in comp for r in comp[pid]["receivers"]]
    site_names = {f"{r['sensor_id']}/{r['axis']}" for r in yaml.safe_load(SITE.read_text())["receivers"]}
    assert expected and all(n in site_names for _p, n in expected)
    assert predicted_pairs(text) == expected
    v = Values()
    v.feed(text)
    for pid, name in expected:
        (r,) = [r for r in comp[pid]["receivers"] if r["receiver"] == name]
        assert v.get("worst", "predicted_ppv_mm_s", passage_id=pid, channel=name) == [r["predicted"]["ppv"] * 1e3]
        assert v.get("worst", "predicted_kb_fmax", passage_id=pid, channel=name) == [r["predicted"]["kb_fmax"]]
        assert f"forces of passage {pid} recorded on /railvib/forces through site seed001_like's mobility of " \
               f"receiver {name}" in text
        # its interval (16 draws), shaded on the history and in the caption; it holds the drawn history's PPV
        # only approximately (the central inputs are not a draw), so only its order is asserted
        (iv,) = v.get("worst", "predicted_ppv_mm_s_interval", passage_id=pid, channel=name)
        assert 0 < iv[0] < iv[1]
    # a worst passage without recorded forces says so in one sentence
    for pid in worst:
        if pid not in comp:
            assert f"no /railvib/forces recorded for passage {pid}." in text


def test_report_of_a_folder_of_bags(ros_env, tmp_path_factory, tmp_path):
    bag, _sensors = recorded_bag(ros_env, tmp_path_factory)
    camp = tmp_path / "campaign"
    for name in ("a", "b"):
        shutil.copytree(bag, camp / "rtest" / name)
    r = railvib("report", camp, "--out", tmp_path / "c.html", "--worst", 1, "--periods", "day")
    assert r.returncode == 0, r.stderr
    text = (tmp_path / "c.html").read_text()
    v = Values()
    v.feed(text)
    # without --site: per worst passage (one per bag) one sentence, no predicted figure
    assert not predicted_pairs(text) and len(worst_ids(text)) == 2
    assert text.count("No predicted time history: the report was made without <code>--site</code>.") == 2
    n = len(json.loads(railvib("analyze", bag, "--json").stdout)["passages"]) if "day" not in _CACHE else \
        len(_CACHE["day"]["passages"])
    assert v.get("passages", "passage_count") == [2 * n] and v.get("campaign", "bags") == [2]
    assert {c.get("data-bag") for c in v.cells if c["section"] == "din4150-3"} == {"0", "1"}
    assert not v.get("din4150-2", "kb_fmax", period="night")


@pytest.mark.parametrize("make, args, pattern", [
    (None, ["missing_dir"], "missing_dir: no such file or directory: expected a bag or a folder of bags"),
    ("file", ["x.txt"], "x.txt: not a directory: expected a bag or a folder of bags"),
    ("empty", ["empty"], "empty: no bag in this folder"),
    ("empty", ["empty", "--periods", "noon"], "--periods 'noon': expected day, night or day,night"),
    ("empty", ["empty", "--worst", "-1"], "argument --worst: expected an integer >= 0, got -1"),
    ("empty", ["empty", "--line", "4"], "argument --line: invalid choice: 4"),
    ("empty", ["empty", "--site", "no_such_site.yaml"], "no_such_site.yaml"),
])
def test_bad_inputs_exit_2_with_one_line(tmp_path, make, args, pattern):
    if make == "file":
        (tmp_path / "x.txt").write_text("x")
    elif make == "empty":
        (tmp_path / "empty").mkdir()
    r = subprocess.run([sys.executable, "-m", "railvib.cli", "report", *[str(tmp_path / a) if i == 0 else a
                                                                        for i, a in enumerate(args)],
                        "--out", str(tmp_path / "r.html")], capture_output=True, text=True, cwd=ROOT)
    assert r.returncode == 2 and pattern in r.stderr and r.stderr.count("\n") == 1, r.stderr
    assert not (tmp_path / "r.html").exists()


def test_bad_output_names_and_missing_chromium(tmp_path):
    (tmp_path / "empty").mkdir()
    base = [sys.executable, "-m", "railvib.cli", "report", str(tmp_path / "empty")]
    for extra, pattern in ((["--out", str(tmp_path / "r.pdf")], "expected a file name ending in .html or .htm"),
                           ([], "the following arguments are required: --out"),
                           (["--out", str(tmp_path / "r.html"), "--pdf", str(tmp_path / "r.png")],
                            "expected a file name ending in .pdf")):
        r = subprocess.run(base + extra, capture_output=True, text=True, cwd=ROOT)
        assert r.returncode == 2 and pattern in r.stderr and r.stderr.count("\n") == 1, r.stderr
    # no Chromium on the PATH: one line naming the Debian package, before any analysis
    import os
    env = dict(os.environ, PATH=str(tmp_path / "nothing_here"))
    r = subprocess.run(base + ["--out", str(tmp_path / "r.html"), "--pdf", str(tmp_path / "r.pdf")],
                       capture_output=True, text=True, cwd=ROOT, env=env)
    assert r.returncode == 2 and r.stderr.count("\n") == 1, r.stderr
    assert "install the Debian package 'chromium'" in r.stderr


def test_find_bags_takes_every_depth(tmp_path):
    """A folder with a bag of its own beside a campaign folder of stamped bags: every bag, at each
    depth (issue 23 item 10: `analyze bags/ --workers 2` said 1/1 and skipped the deeper one); a
    bag's own sub-folders are not searched."""
    from railvib.report.build import find_bags
    for d in ("bags/loose", "bags/camp/20261225T100000Z", "bags/camp/20261225T110000Z", "bags/a/b/c",
              "bags/loose/inner"):
        (tmp_path / d).mkdir(parents=True)
    for d in ("bags/loose", "bags/camp/20261225T100000Z", "bags/camp/20261225T110000Z", "bags/a/b/c",
              "bags/loose/inner"):
        (tmp_path / d / "x_0.mcap").write_bytes(b"")
    got = [str(b.relative_to(tmp_path / "bags")) for b in find_bags(tmp_path / "bags")]
    assert got == ["a/b/c", "camp/20261225T100000Z", "camp/20261225T110000Z", "loose"]
