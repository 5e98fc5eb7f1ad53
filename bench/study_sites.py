"""A multi-site study as a user runs it: ``railvib study`` over 14 sites × 7 speeds × 3 defect
heights (T2006, ballasted track, step-up; 21 passages) in a fresh process, on every core.

The 14 sites are synthetic (railvib.prediction.synthetic_site: the seed-001-like mobility), two
foundation receivers each at 3–16 m from the track, written once into a temporary folder. The
forces of each passage are simulated once and convolved with every site's mobilities
(``railvib study --site FOLDER``); timed end to end from the command's start (imports included).

    ./run python bench/study_sites.py [--sites 14] [--workers 2] [--dask]

Ends with one JSON line: ``{"seconds", "sites", "passages", "predictions", "workers"}``
(predictions: passages × sites).
"""
import argparse
import json
import os
import subprocess
import sys
import tempfile
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)

SPEEDS, HEIGHTS = "20:80:10", "0.5,1,2"


def write_sites(folder: str, n: int) -> None:
    from railvib.prediction.synthetic_site import seed_like_site_mobility
    for k in range(n):
        near = 3.0 + k * 0.5
        name = f"synthetic_{k:02d}"
        seed_like_site_mobility({"front/z": near, "rear/z": near + 5.0}).save(os.path.join(folder, f"{name}.npz"))
        with open(os.path.join(folder, f"{name}.yaml"), "w") as fh:
            fh.write(f"site: {name}\ndin4150_3_line: 2\ndefect: {{id: J{k}, type: step_up, height_mm: 1.0}}\n"
                     f"mobility_file: {name}.npz\nreceivers:\n"
                     "  - {sensor_id: front, axis: z, location: foundation}\n"
                     "  - {sensor_id: rear, axis: z, location: foundation}\n")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--sites", type=int, default=14)
    ap.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    ap.add_argument("--dask", action="store_true", help="on a LocalCluster (railvib study --dask)")
    args = ap.parse_args(argv)
    if args.sites < 1 or args.workers < 1:
        print("study_sites: --sites and --workers must be >= 1", file=sys.stderr)
        return 2
    tmp = tempfile.mkdtemp(prefix="railvib-sites-")
    write_sites(tmp, args.sites)
    cmd = [sys.executable, "-m", "railvib.cli", "study", "--site", tmp, "--speeds", SPEEDS,
           "--heights", HEIGHTS, "--json", "--workers", str(args.workers)] + (["--dask"] if args.dask else [])
    load = os.getloadavg()[0]
    t = time.perf_counter()
    out = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True)
    dt = time.perf_counter() - t
    if out.returncode:
        print(out.stderr, file=sys.stderr)
        return 1
    rows = json.loads(out.stdout.strip().splitlines()[-1])["rows"]
    passages = len({(r["speed_kmh"], r["height_mm"]) for r in rows})
    sites = len({r["site"] for r in rows})
    print(f"{sites} sites x {passages} passages ({len(rows)} receiver rows) in {dt:.1f} s with {args.workers} workers")
    print(json.dumps({"seconds": round(dt, 2), "sites": sites, "passages": passages, "predictions": sites * passages,
                      "rows": len(rows), "workers": args.workers, "dask": args.dask, "load_1min_before": round(load, 2)}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
