"""Many bags at once: ``railvib analyze`` over a campaign folder, several campaigns or a list of
bags, one bag per task, in parallel processes on this machine or on a Dask cluster.

Each bag is analysed by :func:`railvib.analyze.analyze_bag`, exactly as ``railvib analyze BAG``
does alone (the comparator's state does not carry from one bag to the next), so the reports are
the same whichever way the work is spread; they come back in the order of the bags.

- ``workers``: processes on this machine (default one per core; 1 runs in this process).
- ``scheduler``: a Dask scheduler address (``tcp://HOST:PORT``) or a ``dask.distributed.Client``:
  every bag a task on that cluster. The workers must reach the bags at the same paths (a shared
  file system), run the same railvib and have one thread each (``--nthreads 1``: alarm episode
  numbers are counted per process).
"""
from __future__ import annotations

import concurrent.futures as cf
import os
import pathlib
import sys

from railvib.io import json_out


def find_archive_bags(inputs) -> list[pathlib.Path]:
    """Every bag of the inputs (a bag, a campaign folder ``bags_dir/<campaign>``, or a
    ``bags_dir`` holding several campaigns), in input order then by name, each once."""
    from railvib.report.build import find_bags
    out, seen = [], set()
    for p in inputs:
        for b in find_bags(p):
            key = b.resolve()
            if key not in seen:
                seen.add(key)
                out.append(b)
    return out


def _one(path: str, settings, comp_settings):
    """One bag's report, as ``railvib analyze BAG`` alone gives it (its alarm episodes numbered
    from 1 by its own comparator)."""
    from railvib.analyze import analyze_bag
    return analyze_bag(path, settings, comp_settings)


def check_scheduler(addr: str) -> str:
    """``addr`` if it is a Dask scheduler address, else ValueError naming --scheduler."""
    if not str(addr).startswith(("tcp://", "tls://", "inproc://", "ws://", "wss://")):
        raise ValueError(f"--scheduler {addr!r}: expected a Dask scheduler address tcp://HOST:PORT")
    return str(addr)


def _client(scheduler):
    """A dask.distributed Client for an address, or the Client given."""
    try:
        from dask.distributed import Client
    except ImportError:  # pragma: no cover - dask is in requirements.txt
        raise ValueError("--scheduler: dask.distributed is not installed (pip install 'dask[distributed]')") from None
    if isinstance(scheduler, Client):
        return scheduler, False
    addr = check_scheduler(scheduler)
    try:
        return Client(addr, timeout=10), True
    except (OSError, TimeoutError) as exc:
        raise ValueError(f"--scheduler {addr}: no Dask scheduler answers there ({type(exc).__name__})") from None


def analyze_bags(bags, settings, comp_settings=None, workers: int | None = None, scheduler=None,
                 progress="stderr") -> list[dict]:
    """The report of every bag (:func:`railvib.analyze.analyze_bag`), in the order of ``bags``."""
    from railvib.progress import progress_line
    paths = [str(b) for b in bags]
    if not paths:
        raise ValueError("no bags to analyse")
    done = 0
    if scheduler is not None:
        client, own = _client(scheduler)  # before any output: a wrong address is a one-line error
        progress_line(0, len(paths), progress, "analyze", "bags")
        try:
            futures = client.map(_one, paths, settings=settings, comp_settings=comp_settings, pure=False)
            out = []
            for fut in futures:  # in order; each result as soon as it is there
                out.append(fut.result())
                done += 1
                progress_line(done, len(paths), progress, "analyze", "bags")
            return out
        finally:
            if own:
                client.close()
    progress_line(0, len(paths), progress, "analyze", "bags")
    workers = workers or os.cpu_count() or 1
    if workers == 1 or len(paths) == 1:
        out = []
        for p in paths:
            out.append(_one(p, settings, comp_settings))
            done += 1
            progress_line(done, len(paths), progress, "analyze", "bags")
        return out
    out = [None] * len(paths)
    with cf.ProcessPoolExecutor(max_workers=min(workers, len(paths))) as ex:
        futs = {ex.submit(_one, p, settings, comp_settings): i for i, p in enumerate(paths)}
        for fut in cf.as_completed(futs):
            out[futs[fut]] = fut.result()
            done += 1
            progress_line(done, len(paths), progress, "analyze", "bags")
    return out


def many_bags_requested(argv) -> bool:
    """True when ``railvib analyze`` is asked for many bags: --workers, --scheduler or --dask,
    several inputs, or one folder that is not a bag itself."""
    from railvib.report.build import is_bag
    args = list(sys.argv[1:] if argv is None else argv)
    if any(a in ("--workers", "--scheduler", "--dask") or a.startswith(("--workers=", "--scheduler="))
           for a in args):
        return True
    pos = [a for a in args if not a.startswith("-")]
    if len(pos) != 1:
        return len(pos) > 1 and all(pathlib.Path(p).is_dir() for p in pos)
    p = pathlib.Path(pos[0])
    return p.is_dir() and not is_bag(p)


def main(argv=None) -> int:
    """``railvib analyze FOLDER|BAG... [--workers N] [--scheduler tcp://HOST:PORT | --dask]``."""
    from railvib.analyze import comparator_settings, parse_vehicles
    from railvib.cli.analyze import build_parser, print_table
    from railvib.cli import parse_args, positive_int
    from railvib.evaluation import EvaluationSettings
    from railvib.io.tabular import RecordError
    ap = build_parser()
    for act in ap._actions:  # the positional input: one or more bags or folders of bags
        if act.dest == "input":
            act.nargs = "+"
            act.help = "bags, campaign folders (bags_dir/<campaign>) or a bags_dir of several campaigns"
    ap.add_argument("--workers", type=positive_int, default=None,
                    help="many bags: processes on this machine (default one per core)")
    grp = ap.add_mutually_exclusive_group()
    grp.add_argument("--scheduler", default=None,
                     help="many bags: run every bag as a task on the Dask cluster at tcp://HOST:PORT")
    grp.add_argument("--dask", action="store_true",
                     help="many bags: on a Dask cluster of this machine's cores (dask.distributed.LocalCluster)")
    args = parse_args(ap, argv)
    if isinstance(args, int):
        return args
    try:
        ignored = [o for o, v in (("--plot", args.plot), ("--ppv-highpass-hz", args.ppv_highpass_hz),
                                  ("--scale", args.scale), ("--unit", args.unit != "m/s"), ("--site", args.site))
                   if v]
        if ignored:
            raise RecordError(f"{', '.join(ignored)}: apply to one record or bag, not to many bags")
        if args.indicative_kb and not args.allow_low_rate:
            raise RecordError("--indicative-kb: applies with --allow-low-rate (records below 200 Hz)")
        if args.scheduler is not None:
            check_scheduler(args.scheduler)
        bags = find_archive_bags(args.input)
        settings = EvaluationSettings(line=args.line, location=args.location, duration=args.duration, area=args.area,
                                      period=args.period, source=args.source, cycles=args.cycles,
                                      trains_per_hour=args.trains_per_hour, frequency_method=args.frequency_method,
                                      edition=args.edition, train_kind=args.train_kind,
                                      uncertainty_rule=not args.strict_a_u)
        cs = comparator_settings(settings, vehicles=parse_vehicles(args.vehicles),
                                 nominal_speed_kmh=args.nominal_speed_kmh, time_zone=args.time_zone,
                                 working_range=args.working_range, indicative_kb=args.indicative_kb)
        scheduler = args.scheduler
        cluster = None
        if args.dask:
            from dask.distributed import Client, LocalCluster
            cluster = LocalCluster(n_workers=args.workers or os.cpu_count() or 1, threads_per_worker=1)
            scheduler = Client(cluster)
        try:
            reports = analyze_bags(bags, settings, cs, workers=args.workers, scheduler=scheduler)
        finally:
            if cluster is not None:
                scheduler.close()
                cluster.close()
    except (RecordError, ValueError) as exc:
        print(f"railvib analyze: {str(exc).splitlines()[0] if str(exc) else type(exc).__name__}", file=sys.stderr)
        return 2
    for r in reports:
        for w in r["warnings"]:
            print(f"railvib analyze: warning: {w}", file=sys.stderr)
    if args.json:
        print(json_out.dumps({"bags": reports, "n_bags": len(reports)}))
    else:
        for r in reports:
            print(f"== {r['input']}")
            print_table(r)
    return 0
