"""Benchmark of the prediction's interval (railvib.prediction.uncertainty) on this machine.

One passage (T2006, 1 mm step-up joint, 30 km/h, ballasted track) predicted at the four receivers
of ``config/sites/seed001_like.yaml`` with its 90 % interval: every assumed vehicle and track value,
the Hertz constant, a speed s.d. of 1.5 km/h and the mobility's random error drawn.

[1] ``seconds_per_interval``: the default 96 samples, simulated on 2 worker processes and
    propagated, the cache off (the goal of issue 22: at most 10 s on 2 cores); after one warm-up
    run so that the compiled kernels are loaded. ``seconds_from_cache``: the same again with its
    forces from the cache (a repeated prediction).
[2] Enough samples? The same interval from 4 × 96 samples (another seed each): the spread of the
    96-sample bounds against the 384-sample ones, per receiver (``bounds_spread``, relative).

    ./run python bench/uncertainty.py            # about 1 min

Prints what it measures and, last, one JSON line.
"""
from __future__ import annotations

import json
import os
import pathlib
import sys
import tempfile
import time

import numpy as np

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1]))

from railvib.physics import Defect  # noqa: E402
from railvib.prediction import uncertainty as unc  # noqa: E402
from railvib.prediction.site import load_site  # noqa: E402
from railvib.prediction.study import site_paths  # noqa: E402


def main() -> int:
    os.environ["RAILVIB_CACHE_DIR"] = tempfile.mkdtemp(prefix="railvib-bench-cache-")
    mob = load_site(site_paths("seed001_like")[0]).prediction_mobility
    pi = unc.PassageInputs("t2006", "ballasted", Defect("step_up", 1e-3, 5e-3), 30 / 3.6, speed_sd_m_s=1.5 / 3.6)
    unc.force_ensemble(pi, 10, seed=99, workers=2, use_cache=False)          # warm-up
    t = time.perf_counter()
    ens = unc.force_ensemble(pi, unc.DEFAULT_SAMPLES, seed=0, workers=2, use_cache=True)
    t_sim = time.perf_counter() - t
    iv = unc.propagate(ens, mob)
    seconds = time.perf_counter() - t
    t = time.perf_counter()
    again = unc.force_ensemble(pi, unc.DEFAULT_SAMPLES, seed=0, workers=2)
    unc.propagate(again, mob)
    cached = time.perf_counter() - t
    print(f"[1] {unc.DEFAULT_SAMPLES} samples, {len(ens.inputs)} model inputs + the mobility: {seconds:.2f} s "
          f"({t_sim:.2f} s simulating on 2 workers); from the cache {cached:.2f} s (from_cache {again.from_cache})")
    rows = {}
    big = [iv]
    for seed in (1, 2, 3):
        big.append(unc.propagate(unc.force_ensemble(pi, unc.DEFAULT_SAMPLES, seed=seed, workers=2, use_cache=False),
                                 mob, seed=seed + 10))
    spread = {}
    for r in mob.receivers:
        pooled = np.concatenate([b.samples[r]["ppv_mm_s"] for b in big])
        lo4, hi4 = unc.order_bounds(pooled, 0.9)
        each = np.array([b.bounds(r, "ppv_mm_s") for b in big])
        spread[r] = float(max(np.max(np.abs(each[:, 0] / lo4 - 1)), np.max(np.abs(each[:, 1] / hi4 - 1))))
        d = iv.as_dict(r)
        rows[r] = {"ppv_mm_s": d["ppv_mm_s"], "ppv_mm_s_384": [lo4, hi4], "largest_source": d["largest_source"],
                   "sources": d["sources"]}
        print(f"    {r}: PPV 90 % {d['ppv_mm_s'][0]:.3g}–{d['ppv_mm_s'][1]:.3g} mm/s (96 samples), "
              f"{lo4:.3g}–{hi4:.3g} (384); mostly {d['largest_source']} {d['sources']}")
    print(f"[2] the bounds of four 96-sample intervals within {100 * max(spread.values()):.1f} % of the 384-sample one")
    print(json.dumps({"seconds_per_interval": round(seconds, 3), "seconds_simulating": round(t_sim, 3),
                      "seconds_from_cache": round(cached, 3), "samples": unc.DEFAULT_SAMPLES,
                      "model_inputs": len(ens.inputs), "bounds_spread": {k: round(v, 4) for k, v in spread.items()},
                      "receivers": rows, "goal_seconds": 10.0, "goal_met": seconds <= 10.0}))
    return 0 if seconds <= 10.0 else 1


if __name__ == "__main__":
    raise SystemExit(main())
