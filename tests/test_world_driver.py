"""The ``sim`` backend: a simulated world behind the sensor driver (core without ROS, then the node over DDS)."""
import dataclasses
import json
import pathlib
import time

import numpy as np
import pytest
import yaml

from railvib.acquisition.chunker import FLAG_CLIPPED
from railvib.acquisition.config import load_device_config
from railvib.acquisition.driver import Acquisition
from railvib.config import ConfigError
from tests.conftest import start, stop

ROOT = pathlib.Path(__file__).resolve().parents[1]
WORLD = ROOT / "config" / "worlds" / "tram_line_seed.yaml"
SENSORS = ROOT / "config" / "sensors" / "world_tram_line.yaml"
LSB_V = 2.5 / 2 ** 23


def world_file(tmp_path, **changes):
    d = yaml.safe_load(WORLD.read_text())
    for key, value in changes.items():
        *path, last = key.split(".")
        target = d
        for p in path:
            target = target.setdefault(p, {})
        target[last] = value
    p = tmp_path / "world.yaml"
    p.write_text(yaml.safe_dump(d, sort_keys=False))
    return p


def sensors_file(tmp_path, world, backend_extra="", sensitivity=28.8, calib_extra="", channels=None,
                 name="sensors.yaml"):
    d = yaml.safe_load(SENSORS.read_text())
    text = f"""device: sim_test
chunk_s: 0.05
backend: {{type: sim, world: {world}, seed: 1{backend_extra}}}
sensors:
"""
    for s in d["sensors"]:
        axes = [a for a in s["axes"] if channels is None or a["channel"] in channels]
        if not axes:
            continue
        text += f"  - {{id: {s['id']}, kind: geophone, location: {s['location']}, axes: [\n"
        text += ",\n".join(f"      {{axis: {a['axis']}, channel: {a['channel']}, calibration: {{input: geophone, "
                           f"volts_per_count: {LSB_V!r}, sensitivity: {sensitivity}, natural_frequency_hz: 4.5, "
                           f"damping: 0.7, full_scale_counts: 8388607{calib_extra}}}}}" for a in axes)
        text += "]}\n"
    p = tmp_path / name
    p.write_text(text)
    return p


def run_fast(path, duration_s):
    """Every chunk of ``duration_s`` of the world through the driver's core, as fast as it goes."""
    cfg = load_device_config(path)
    cfg = dataclasses.replace(cfg, backend=dict(cfg.backend, pace="fast", duration_s=duration_s))
    acq = Acquisition(cfg)
    acq.start()
    chunks = []
    while not acq.backend.finished:
        chunks += acq.step(0)
    chunks += acq.step(0)
    by = {}
    for c in chunks:
        by.setdefault(c.sensor_id, []).append(c)
    return acq, by


def test_passage_through_the_driver_matches_the_truth_and_sits_on_the_adc_lattice(tmp_path):
    """First passage (8 s after the start): the foundation's PPV (calibrated, geophone response not
    corrected) is in seed 001's range, within 3 % of the noise-free truth seen through the geophone's
    response (the noise is ~1000× smaller) and within 15 % of the ground's own (the uncorrected
    geophone misses the moving loads' content below 5 Hz); calibrated samples are whole ADC steps."""
    truth = tmp_path / "truth.jsonl"
    acq, by = run_fast(sensors_file(tmp_path, WORLD, f", truth_path: {truth}"), 14.0)
    found = np.concatenate([c.samples for c in by["foundation"]], axis=1)          # [x, y, z]
    assert found.shape == (3, 14 * 1024)
    recs = [json.loads(x) for x in truth.read_text().splitlines()]
    assert recs[0]["kind"] == "world" and recs[0]["seed"] == 1
    p = next(r for r in recs if r["kind"] == "passage")
    assert 20 <= p["speed_kmh"] <= 60 and 0 <= p["payload_kg"] <= 8000 and p["defect"]["kind"] == "step_up"
    for i, axis in enumerate("xyz"):
        ppv = np.abs(found[i]).max() * 1e3
        true, geo = p["ppv_true_mm_s"][f"foundation/{axis}"], p["ppv_geophone_mm_s"][f"foundation/{axis}"]
        print(f"foundation/{axis}: PPV {ppv:.3f} mm/s (truth {true:.3f}, through the geophone {geo:.3f})")
        assert ppv == pytest.approx(geo, rel=0.03)
        assert ppv == pytest.approx(true, rel=0.15)
    assert 0.1 < np.abs(found).max() * 1e3 < 13.0
    step = LSB_V / 28.8
    k = found / step
    assert np.allclose(k, np.round(k), atol=1e-6)
    assert not any(c.flags & FLAG_CLIPPED for c in sum(by.values(), []))


def test_noise_floor_in_a_quiet_period_matches_the_configured_level(tmp_path):
    """No trams, no road traffic: 40 s of microtremor + self-noise, calibrated with the geophone
    response corrected down to 0.3 Hz (flat within 0.5 % at 1 Hz), so the r.m.s. over the configured
    band 1–50 Hz (from the record's spectrum) must be the configured 3e-6 m/s. Self-noise (2 µV over
    0–512 Hz → 2e-8 m/s in band) and quantisation (8.6e-8 V r.m.s.) add < 0.1 %; 40 s of ~10 Hz-wide
    noise estimate the r.m.s. to ±5 %, hence 20 %."""
    w = world_file(tmp_path, **{"traffic.first_passage_s": 600.0, "noise.road.rate_per_hour": 0.0})
    sens = sensors_file(tmp_path, w, calib_extra=", correct_response: true, corrected_corner_hz: 0.3")
    _, by = run_fast(sens, 45.0)
    configured = yaml.safe_load(WORLD.read_text())["noise"]["microtremor"]["rms_m_s"]
    for sid, chunks in by.items():
        v = np.concatenate([c.samples for c in chunks], axis=1)[:, 5 * 1024:]     # the correction settles
        n = v.shape[1]
        spec = np.fft.rfft(v, axis=1)
        f = np.fft.rfftfreq(n, 1 / 1024.0)
        band = (f >= 1.0) & (f <= 50.0)
        rms = np.sqrt(2 * np.sum(np.abs(spec[:, band]) ** 2, axis=1)) / n
        print(sid, "band r.m.s.", rms, "m/s")
        assert np.all(np.abs(rms / configured - 1) < 0.2)


def test_clipping_sets_full_scale_samples_and_the_chunk_flag(tmp_path):
    """A geophone 1000× too sensitive for the ADC: the passage drives it past ±2.5 V; those samples
    read exactly full scale (8388607 or −8388608 counts → ±2.5 V / S) and their chunks are flagged."""
    w = world_file(tmp_path, **{"instrument.sensitivity_v_per_m_s": 28800.0, "traffic.first_passage_s": 4.0})
    sens = sensors_file(tmp_path, w, sensitivity=28800.0, channels=["track_edge/z"])
    _, by = run_fast(sens, 7.0)
    chunks = by["track_edge"]
    full = 2.5 / 28800.0
    flagged = [c for c in chunks if c.flags & FLAG_CLIPPED]
    assert flagged and len(flagged) < len(chunks)
    for c in chunks:
        top = np.abs(c.samples).max()
        if c.flags & FLAG_CLIPPED:
            assert top == pytest.approx(full, rel=LSB_V / 2.5 * 2)     # within a step of full scale
        else:
            assert top < full * (1 - 1e-6)


def test_sensors_file_with_a_sim_backend_is_validated(tmp_path):
    good = sensors_file(tmp_path, WORLD)
    assert load_device_config(good).backend["world"] == str(WORLD)
    # a channel the world does not have
    bad = tmp_path / "bad_channel.yaml"
    bad.write_text(good.read_text().replace("channel: track_edge/z", "channel: track_edge/q"))
    with pytest.raises(ConfigError) as exc:
        load_device_config(bad)
    assert exc.value.path == str(bad) and exc.value.field == "sensors[0].axes[0].channel"
    assert "foundation/z" in str(exc.value)
    # no such world; a bad pace
    for text, field in ((good.read_text().replace(str(WORLD), "config/worlds/nowhere.yaml"), "backend.world"),
                        (good.read_text().replace("seed: 1", "seed: 1, pace: slow"), "backend.pace")):
        bad.write_text(text)
        with pytest.raises(ConfigError) as exc:
            load_device_config(bad)
        assert exc.value.path == str(bad) and exc.value.field == field
    # a broken world file: the error names the world file and its field
    w = world_file(tmp_path, **{"ground.poisson_ratio": 0.7})
    with pytest.raises(ConfigError) as exc:
        load_device_config(sensors_file(tmp_path, w, name="s2.yaml"))
    assert exc.value.path == str(w) and exc.value.field == "ground.poisson_ratio"


def test_sensor_driver_node_publishes_world_chunks_over_dds(ros_env, tmp_path):
    """The real sensor_driver process with the sim backend (real-time pace, 3 s of world time) and a
    subscriber in its own process, in an isolated domain: consecutive chunks of 51 samples per axis
    (0.05 s × 1024 Hz) stamped by the world's clock, for the sensors of the file."""
    w = world_file(tmp_path, **{"traffic.first_passage_s": 1.5})
    sens = sensors_file(tmp_path, w, ", pace: realtime, duration_s: 3.0", channels=["foundation/z", "far_field/z"])
    out_file = tmp_path / "chunks.jsonl"
    with open(out_file, "w") as fh:
        sub = start(["-m", "nodes.echo", "/railvib/sensors/foundation", "--timeout", "45"], ros_env, stdout=fh)
        time.sleep(1.0)
        drv = start(["-m", "nodes.sensor_driver", "--ros-args", "-p", f"sensors_file:={sens}"], ros_env)
        try:
            drv.wait(45)
        finally:
            d_out, d_err = stop(drv)
        t_end = time.monotonic() + 10
        while time.monotonic() < t_end and len(out_file.read_text().splitlines()) < 60:
            time.sleep(0.2)
        stop(sub)
    assert drv.returncode == 0, d_err
    msgs = [json.loads(x)["msg"] for x in out_file.read_text().splitlines() if x.strip()]
    assert len(msgs) >= 55, len(msgs)             # 3 s / 0.05 s = 60 chunks, the last partial
    epoch = yaml.safe_load(WORLD.read_text())["start_epoch_s"]
    for m in msgs[:50]:
        assert m["sensor_id"] == "foundation" and m["axes"] == ["z"] and m["sample_rate"] == 1024.0
        assert m["samples_per_axis"] == 51 and m["header"]["frame_id"] == "foundation"
        stamp = m["header"]["stamp"]["sec"] + m["header"]["stamp"]["nanosec"] * 1e-9
        assert stamp == pytest.approx(epoch + m["sequence"] * 51 / 1024.0, abs=1e-6)
    seqs = [m["sequence"] for m in msgs]
    assert seqs == list(range(seqs[0], seqs[0] + len(seqs)))
    peak = max(np.abs(np.array(m["samples"])).max() for m in msgs)
    assert 1e-4 < peak < 13e-3                    # the passage at 1.5 s is in the 3 s


def test_a_restarted_sim_driver_continues_its_world_where_it_stopped(tmp_path):
    """Issue 23 item 5: with the driver's state_path, a sim driver restarted (by `up`) continues its
    world at the saved position instead of starting it again at its epoch (which put sample time
    19.3 s back): the same samples as the first run's, the stream's clock going on."""
    from railvib.acquisition.backends.sim_world import SimWorldBackend
    first = SimWorldBackend(WORLD, seed=1, pace="fast", duration_s=20.0)
    first.start()
    blocks = []
    while not blocks or blocks[-1].t0_s < first.world.epoch_s + 6.0:
        blocks += first.poll(0.0)
    stamp = blocks[-1].t0_s                     # where the first run "stopped"
    again = SimWorldBackend(WORLD, seed=1, pace="fast", duration_s=20.0)
    again.start()
    assert again.identity() == first.identity()
    again.seek(stamp)
    nxt = again.poll(0.0)
    assert nxt[0].t0_s == pytest.approx(stamp) and again.counters.notes["resumed_at_world_s"] == pytest.approx(
        stamp - first.world.epoch_s)
    same = [b for b in blocks if b.t0_s == blocks[-1].t0_s and b.channel == nxt[0].channel]
    assert np.array_equal(same[0].values, nxt[0].values)     # the same world, the same samples
    # through the driver: the state file written by the first run makes the second resume there
    from railvib.acquisition.driver import Acquisition
    sens = sensors_file(tmp_path, WORLD, ", pace: fast, duration_s: 40.0")
    cfg = load_device_config(sens)
    state = tmp_path / "drv.json"
    a1 = Acquisition(cfg, state_path=str(state))
    a1.start()
    a1.step(0.0)                                  # 10 s of world a poll (fast pace)
    a1.step(0.0)                                  # the first call's chunks count as handed out now
    a1.save_state()
    saved = json.loads(state.read_text())["resume_stamp_s"]
    a2 = Acquisition(load_device_config(sens), state_path=str(state))
    a2.start()
    assert a2.resumed_at_s == pytest.approx(saved) and saved > a2.backend.world.epoch_s + 3.9
    later = []
    for _ in range(5):
        later += a2.step(0.0)
        if later:
            break
    assert later and min(c.t0_s for c in later) == pytest.approx(saved, abs=1e-6)
