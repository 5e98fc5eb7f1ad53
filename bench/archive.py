"""Archive re-evaluation: ``railvib analyze`` over 24 h of 12-channel bags, on every core.

The bags are those of ``bench/replay.py`` (4 three-axis sensors at 2048 Hz in 50 ms chunks, noise
and a tram-like burst every 90 s; serialized with rclpy, written by railvib's BagWriter), one per
``--bag-minutes`` (default 60), hour after hour, each with its own noise. They are generated once
into ``--cache`` (default /tmp/railvib-archive-cache, outside the repository; a bag counts once
its ``.complete`` marker is written) and re-used by later runs. Then every bag is analysed as
``railvib analyze DIR --workers N`` does (railvib.archive.analyze_bags: one bag per task, in
``--workers`` processes, or on a Dask cluster with ``--scheduler tcp://HOST:PORT``), timed end
to end (pool start-up included). ``realtime_factor`` = recorded seconds / wall-clock seconds;
``realtime_factor_cpu`` = recorded seconds / (CPU seconds of this process and its workers / workers):
what the workers would reach with a core each to themselves (the machine is often shared).

    ./run python bench/archive.py [--hours 24] [--bag-minutes 60] [--workers 2] [--scheduler ADDR]

Ends with one JSON line: ``{"realtime_factor", "realtime_factor_cpu", "cpu_s", "workers", "hours", "bags",
"cache_gb", ...}``.
"""
import argparse
import concurrent.futures as cf
import json
import os
import pathlib
import resource
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

T0 = 1.8e9  # the first bag's first sample [s, epoch]


def _write(path: str, minutes: float, seed: int, t0: float) -> float:
    from replay import write_bag
    secs = write_bag(path, minutes, seed=seed, t0=t0)
    pathlib.Path(path, ".complete").write_text(f"{secs}\n")
    return secs


def ensure_cache(cache: pathlib.Path, hours: float, bag_minutes: float, workers: int) -> list:
    """The campaign folder's bags (generated where missing): [(path, seconds)]."""
    camp = cache / f"bags_{bag_minutes:g}min" / "archive"
    n = int(round(hours * 60 / bag_minutes))
    todo, bags = [], []
    for k in range(n):
        t0 = T0 + k * bag_minutes * 60
        p = camp / time.strftime("%Y_%m_%d-%H_%M_%S", time.gmtime(t0))
        bags.append(p)
        if not (p / ".complete").is_file():
            todo.append((str(p), bag_minutes, 100 + k, t0))
    if todo:
        print(f"generating {len(todo)} bags of {bag_minutes:g} min into {camp} (once) ...", flush=True)
        t = time.perf_counter()
        for path, *_ in todo:
            import shutil
            shutil.rmtree(path, ignore_errors=True)
        with cf.ProcessPoolExecutor(max_workers=workers) as ex:
            for i, _ in enumerate(ex.map(_write, *zip(*todo))):
                print(f"  {i + 1}/{len(todo)} bags", flush=True)
        print(f"generated in {time.perf_counter() - t:.0f} s", flush=True)
    return [(p, float((p / ".complete").read_text())) for p in bags]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--hours", type=float, default=24.0)
    ap.add_argument("--bag-minutes", type=float, default=60.0)
    ap.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    ap.add_argument("--scheduler", default=None, help="a Dask scheduler tcp://HOST:PORT instead of local processes")
    ap.add_argument("--cache", type=pathlib.Path, default=pathlib.Path("/tmp/railvib-archive-cache"))
    ap.add_argument("--generate-only", action="store_true", help="fill the cache and stop")
    args = ap.parse_args(argv)
    if not (args.hours > 0 and args.bag_minutes > 0 and args.workers >= 1):
        print("archive: --hours and --bag-minutes must be > 0, --workers >= 1", file=sys.stderr)
        return 2
    bags = ensure_cache(args.cache, args.hours, args.bag_minutes, args.workers)
    if args.generate_only:
        return 0
    seconds = sum(s for _p, s in bags)
    size = sum(f.stat().st_size for p, _s in bags for f in p.iterdir())
    from railvib.archive import analyze_bags
    from railvib.evaluation import EvaluationSettings
    load = os.getloadavg()[0]

    def cpu():
        return sum(r.ru_utime + r.ru_stime for r in (resource.getrusage(resource.RUSAGE_SELF),
                                                      resource.getrusage(resource.RUSAGE_CHILDREN)))
    c0 = cpu()
    t = time.perf_counter()
    reps = analyze_bags([p for p, _s in bags], EvaluationSettings(), workers=args.workers, scheduler=args.scheduler,
                        progress=sys.stderr)
    dt = time.perf_counter() - t
    cpu_s = cpu() - c0   # the pool's workers have ended: their CPU time is in RUSAGE_CHILDREN
    alarms = sum(len(r["alarms"]) for r in reps)
    passages = sum(len(r["passages"]) for r in reps)
    print(f"re-evaluated {seconds / 3600:.1f} h ({len(bags)} bags, {size / 1e9:.2f} GB, 12 channels at 2048 Hz; "
          f"{alarms} alarms, {passages} passages) in {dt:.1f} s with {args.workers} workers: "
          f"{seconds / dt:.0f}x real time")
    print(json.dumps({"realtime_factor": round(seconds / dt, 1),
                      "realtime_factor_cpu": round(seconds / (cpu_s / args.workers), 1) if args.scheduler is None
                      else None, "cpu_s": round(cpu_s, 1), "workers": args.workers,
                      "scheduler": args.scheduler, "hours": round(seconds / 3600, 3), "bags": len(bags),
                      "cache_gb": round(size / 1e9, 2), "wall_s": round(dt, 1), "load_1min_before": round(load, 2),
                      "load_1min_after": round(os.getloadavg()[0], 2)}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
