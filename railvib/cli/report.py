"""``railvib report BAG|CAMPAIGN_DIR --out report.html [--pdf report.pdf] [--worst N] [--site SITE.yaml]``: the campaign report."""
from __future__ import annotations

import sys
import time

from railvib.cli import Parser, number, output_file, parse_args

#: options of ``railvib analyze`` that apply to a bag and are offered here with the same meaning
ANALYSIS_OPTIONS = ("line", "location", "duration", "area", "source", "cycles", "trains_per_hour",
                    "frequency_method", "vehicles", "nominal_speed_kmh")


def build_parser():
    import pathlib
    from railvib.cli import analyze
    ap = Parser(prog="railvib report", description=__doc__.split("\n")[0].split(": ", 1)[1] +
                " One self-contained HTML file (figures inline, no external URL), optionally printed to PDF.")
    ap.add_argument("input", type=pathlib.Path,
                    help="a bag directory, or a folder of bags (a campaign: one report over all of them)")
    ap.add_argument("--out", required=True, type=output_file(".html", ".htm"), help="the HTML file to write")
    ap.add_argument("--pdf", type=output_file(".pdf"),
                    help="also print the report to this PDF through headless Chromium (Debian package chromium)")
    ap.add_argument("--worst", type=number(0, integer=True, lo_open=False), default=3,
                    help="how many passages [-] (largest measured PPV) are shown with their time histories, "
                         "KB_F(t) and spectra (default 3; 0: none)")
    ap.add_argument("--site", type=pathlib.Path, default=None,
                    help="a site file (config/sites/*.yaml): the worst passages' recorded /railvib/forces through "
                         "its mobilities give their predicted velocity and KB_F(t) beside the measured ones at each "
                         "receiver, as railvib analyze BAG --site (default: none, no predicted histories)")
    ap.add_argument("--samples", type=number(10, 5000, lo_open=False, integer=True), default=96,
                    help="with --site: Monte Carlo samples [-] of each worst passage's predicted interval, shaded on its "
                         "history (default 96; railvib.prediction.uncertainty)")
    ap.add_argument("--no-interval", action="store_true", help="with --site: the predicted histories without their "
                    "interval")
    ap.add_argument("--periods", default="day,night",
                    help="DIN 4150-2 periods judged, comma-separated: day, night or both (default day,night; the "
                         "first is the main analysis, whose alarms and passages are shown)")
    group = ap.add_argument_group("analysis options (as railvib analyze; defaults: line 2, foundation, short-term, "
                                  "residential, surface tram)")
    for act in analyze.build_parser()._actions:
        if act.dest in ANALYSIS_OPTIONS:
            group._add_action(act)
    return ap


def parse_periods(text: str) -> tuple:
    items = [p.strip() for p in text.split(",") if p.strip()]
    if not items or any(p not in ("day", "night") for p in items) or len(set(items)) != len(items):
        raise ValueError(f"--periods {text!r}: expected day, night or day,night")
    return tuple(items)


def main(argv=None) -> int:
    from railvib.cli import analyze
    from railvib.io.tabular import RecordError
    from railvib.report.build import collect
    from railvib.report.html import render
    from railvib.report.pdf import PdfError, chromium, print_pdf
    args = parse_args(build_parser(), argv)
    if isinstance(args, int):
        return args
    t0 = time.perf_counter()
    try:
        periods = parse_periods(args.periods)
        if args.pdf is not None:
            chromium()           # before the analysis: a missing browser is known at once
        site = None
        if args.site is not None:
            from railvib.prediction.site import load_site
            site = load_site(args.site)
        base = analyze.build_parser().parse_args([str(args.input)])
        for dest in ANALYSIS_OPTIONS:
            setattr(base, dest, getattr(args, dest))
        rep = collect(args.input, base, periods, args.worst, site=site,
                      interval_samples=0 if args.no_interval else args.samples)
        text = render(rep)
        args.out.write_text(text, encoding="utf-8")
        print(f"railvib report: {args.out} ({len(text.encode()) / 1e6:.2f} MB, {len(rep['bags'])} bag"
              f"{'s' if len(rep['bags']) != 1 else ''}, {sum(len(b['passages']) for b in rep['bags'])} passages)",
              file=sys.stderr)
        if args.pdf is not None:
            print_pdf(args.out, args.pdf)
            print(f"railvib report: {args.pdf}", file=sys.stderr)
    except (RecordError, ValueError, PdfError) as exc:   # BagError and ConfigError are ValueErrors too
        print(f"railvib report: {str(exc).splitlines()[0] if str(exc) else type(exc).__name__}", file=sys.stderr)
        return 2
    for w in rep["warnings"]:
        print(f"railvib report: warning: {w}", file=sys.stderr)
    print(f"railvib report: done in {time.perf_counter() - t0:.1f} s", file=sys.stderr)
    return 0


