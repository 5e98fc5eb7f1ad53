"""``railvib analyze INPUT``: DIN 4150-3 / DIN 4150-2 / FTA metrics of a recorded velocity file."""
from __future__ import annotations

import pathlib
import sys

from railvib.io import json_out
from railvib.analyze import run
from railvib.cli import PLOT_SUFFIXES, Parser, number, output_file, parse_args, positive_float
from railvib.io.tabular import RecordError


def build_parser() -> Parser:
    ap = Parser(prog="railvib analyze", description=__doc__.split("\n")[0])
    ap.add_argument("input", type=pathlib.Path,
                    help="CSV (time,<channels>...), multichannel WAV, a bag directory, or a sensors file "
                         "(config/sensors/*.yaml) with a file backend (CSV/WAV/NPZ, calibrated as the driver does)")
    ap.add_argument("--unit", default="m/s", choices=["m/s", "mm/s"], help="unit of the CSV columns")
    ap.add_argument("--scale", type=positive_float, help="WAV: the velocity of full scale [m/s]")
    ap.add_argument("--line", type=int, default=2, choices=[1, 2, 3], help="DIN 4150-3 building line [-]")
    ap.add_argument("--location", default="foundation", choices=["foundation", "top_floor", "floor_slab"],
                    help="DIN 4150-3 location of every channel of a CSV or WAV (a bag's or sensors file's own "
                         "locations take precedence)")
    ap.add_argument("--locations", default=None, metavar="CH=LOC,...",
                    help="CSV/WAV: the DIN 4150-3 location of single channels or sensors (geo=top_floor judges "
                         "geo_x, geo_y, geo_z at the top floor); the others take --location (default: none)")
    ap.add_argument("--duration", default="short_term", choices=["short_term", "long_term"],
                    help="DIN 4150-3 vibration duration (Table 1/2 short-term, Table 3/4 long-term)")
    ap.add_argument("--area", default="residential",
                    choices=["industrial", "commercial", "mixed", "residential", "special"], help="DIN 4150-2 area")
    ap.add_argument("--period", default="day", choices=["day", "night"], help="DIN 4150-2 period (day 06-22, night 22-06)")
    ap.add_argument("--source", default="surface_tram",
                    choices=["general", "road", "rail", "surface_tram", "underground_rail"],
                    help="DIN 4150-2 rules: general (rest hours weighted), road, rail traffic, surface tram "
                         "(1999: A_u and A_r ×1.5), underground rail (night investigation value 0.3)")
    ap.add_argument("--edition", default="1999", choices=["1999", "2023"],
                    help="DIN 4150-2 edition: 1999, or the 2023 draft (rail: one interval per passage, "
                         "KB_Fmax = 1.5 KB_FTm,Zug, weighting by --train-kind; needs --cycles passage and "
                         "--trains-per-hour)")
    ap.add_argument("--train-kind", default="tram_metro",
                    choices=["tram_metro", "s_bahn", "passenger", "freight", "freight_long"],
                    help="2023 draft, rail: the kind of train of Table 2 (its weighting factor)")
    ap.add_argument("--strict-a-u", action="store_true",
                    help="1999: do not apply the 15 %% measurement-uncertainty rule above A_u (5.4)")
    ap.add_argument("--cycles", default="clock", choices=["clock", "passage"],
                    help="30 s clock cycles, or the whole record as one cycle (one passage)")
    ap.add_argument("--trains-per-hour", type=number(0, 120),
                    help="passages per hour the record stands for (KB_FTr) [1/h], in (0, 120]")
    ap.add_argument("--frequency-method", default="zero_crossings", choices=["zero_crossings", "spectrum"],
                    help="DIN 4150-3 dominant frequency: from the zero crossings around the peak or the spectrum")
    ap.add_argument("--ppv-band-limit", action="store_true",
                    help="take PPV, frequency and VdB after the DIN 45669-1 band limitation 1-80 Hz (CSV/WAV "
                         "records); the output says what PPV was taken after (din4150_3.ppv_filter)")
    ap.add_argument("--ppv-highpass-hz", type=positive_float,
                    help="high-pass the velocity before PPV [Hz], above 0 and below half the sample rate")
    ap.add_argument("--allow-low-rate", action="store_true",
                    help="below 200 Hz report PPV, frequency and VdB with KB_F 'not evaluated' instead of refusing")
    ap.add_argument("--vehicles", default=None,
                    help="comma-separated vehicle ids (config/vehicles) to identify each passage and estimate its "
                         "speed from the axle-impact train (default: all; 'none': no estimate)")
    ap.add_argument("--nominal-speed-kmh", type=number(0.0, 360.0), default=None,
                    help="speed reported (method nominal) for a passage without an estimate [km/h], in (0, 360] "
                         "(as railvib simulate)")
    ap.add_argument("--site", type=pathlib.Path, default=None,
                    help="a bag: compare each passage with its prediction from the recorded /railvib/forces through "
                         "this site's mobilities (config/sites/*.yaml), as the live comparator does")
    ap.add_argument("--time-zone", default="UTC",
                    help="IANA time zone of the DIN 4150-2 day (06-22) and night (22-06) periods of a bag or sensors "
                         "file: the verdict of every period of a multi-day record (default UTC)")
    ap.add_argument("--working-range", default="railway", choices=["railway", "building"],
                    help="DIN 45669-1 working range of the DIN 45672-2 passage values: railway 4-315 Hz (needs "
                         "fs >= 630 Hz), building 1-80 Hz")
    ap.add_argument("--indicative-kb", action="store_true",
                    help="with --allow-low-rate, 50-200 Hz: an indicative KB_F (band-limited below 0.4 fs), flagged "
                         "'indicative (fs < 200 Hz)' in every output")
    ap.add_argument("--json", action="store_true", help="print one JSON object")
    ap.add_argument("--plot", type=output_file(*PLOT_SUFFIXES),
                    help="write velocity, KB_F, spectrum and DIN 4150-3 chart (PNG, PDF or SVG)")
    return ap


def _when(t_s: float) -> str:
    """A sample-clock time for people: UTC for epoch stamps, seconds for record time."""
    if t_s > 1e9:
        import datetime
        return datetime.datetime.fromtimestamp(t_s, datetime.timezone.utc).strftime("%Y-%m-%d %H:%M:%S.%f")[:-3]
    return f"t = {t_s:9.3f} s"


def location_of(d3: dict) -> str:
    """The DIN 4150-3 location a channel is judged at, from its class text ("line 2, top floor, short-term")."""
    parts = str(d3.get("class", "")).split(", ")
    return parts[1] if len(parts) == 3 else "-"


def print_table(report, out=None):
    """The table of ``railvib analyze`` (channels sorted by name, each with its DIN 4150-3 location)."""
    out = out or sys.stdout
    s = report["settings"]
    print(f"{report['input']}: {len(report['channels'])} channels, {report['duration_s']:.2f} s at "
          f"{report['sample_rate_hz'] or 0:g} Hz", file=out)
    classes = sorted({c["din4150_3"]["class"] for c in report["channels"].values()})
    print(f"DIN 4150-3 {' / '.join(classes) or '-'}; DIN 4150-2 {s['area']}, {s['period']}, {s['source']}", file=out)
    # every column after the first two starts with a space, so a value wider than its column (an absurd
    # level, a file in the wrong unit) still stands apart from its neighbours
    hdr = (f"{'channel':<14}{'location':<12} {'PPV mm/s':>9} {'f Hz':>7} {'limit mm/s':>10} {'util':>6}  {'4150-3':<9}"
           f" {'KB_Fmax':>8} {'KB_FTm':>7} {'KB_FTr':>7}  {'4150-2':<13} {'VdB':>5}")
    print(hdr, file=out)
    fmt = lambda x, p: "-" if x is None else f"{x:.{p}f}"  # noqa: E731
    notes = []
    for name, c in sorted(report["channels"].items()):    # a stable order, whatever the arrival order
        d3, d2 = c["din4150_3"], c["din4150_2"]
        print(f"{name:<14}{location_of(d3):<12} {c['ppv_mm_s']:>9.3f} {fmt(c['dominant_frequency_hz'], 1):>7} "
              f"{fmt(d3['limit_mm_s'], 2):>10} {fmt(d3['utilisation'], 2):>6}  {d3['verdict']:<9} "
              f"{fmt(c['kb_fmax'], 3):>8} {fmt(c['kb_ftm'], 3):>7} {fmt(d2['kb_ftr'], 3):>7}  "
              f"{d2['verdict'] + ('*' if d2['investigate'] else ''):<13} {fmt(c['vdb_max'], 1):>5}", file=out)
        notes += [f"{name}: {n}" for n in d3.get("notes", []) + d2.get("notes", []) if f"{name}: {n}" not in notes]
    for n in notes:
        print(f"note {n}", file=out)
    other = sorted({pv["period"] for pv in report.get("periods", [])} - {s["period"]})
    if s["period"] in ("day", "night") and other:
        print(f"note the table's DIN 4150-2 columns use the {s['period']} limits (--period {s['period']}); the "
              f"DIN 4150-2 lines below judge each period of the sample clock, {' and '.join(other)} too", file=out)
    for pv in report.get("periods", []):
        axes = ", ".join(f"{a} KB_Fmax {fmt(x['kb_fmax'], 3)} KB_FTm {fmt(x['kb_ftm'], 3)} KB_FTr {fmt(x['kb_ftr'], 3)} "
                         f"{x['verdict']}" for a, x in pv["axes"].items())
        print(f"DIN 4150-2 {pv['period']:<5} {pv['date']} {pv['sensor_id']}: {pv['overall']}"
              f"{'' if pv['complete'] else ' (period not ended)'}, coverage {pv['coverage']:.0%}; {axes}"
              f"{'; KB ' + pv['kb_note'] if pv.get('kb_note') else ''}", file=out)
    for n in report.get("din4150_2_verdict_notes", []):
        print(f"note {n}", file=out)
    for a in report.get("alarms", []):
        print(f"{_when(a['t_s'])}  {a['text']}", file=out)
    for p in report.get("passages", []):
        if p.get("speed_method") == "axle_spacing":
            what = (f"{p['vehicle']} (score {p['vehicle_score']:.2f}) at {p['speed_kmh']:.1f} ± "
                    f"{p['speed_uncertainty_kmh']:.2f} km/h from the axle spacing")
        elif p.get("speed_method"):
            sp = f", nominal {p['speed_kmh']:.1f} km/h" if p.get("speed_kmh") is not None else ""
            what = f"speed {p['speed_method']}{sp}" + (f": {p['speed_note']}" if p.get("speed_note") else "")
        else:
            what = ""
        print(f"{_when(p['t_start_s'])}  PASSAGE {p['passage_id']}, {p['t_end_s'] - p['t_start_s']:.2f} s"
              + (f"; {what}" if what else "") + (f"; KB {p['kb_note']}" if p.get("kb_note") else ""), file=out)
        for ch, r in (p.get("din45672_2") or {}).items():
            if r.get("evaluated"):
                print(f"    DIN 45672-2 {ch}: T1 {r['t1_s']:.2f} s, T2 {r['t2_s']:.2f} s, T3 {r['t3_s']:.2f} s, "
                      f"v_T1 {r['rms_t1_m_s'] * 1e3:.3f} mm/s, v_T2 {r['rms_t2_m_s'] * 1e3:.3f} mm/s, "
                      f"L_vE {fmt(r['l_ve_db'], 1)} dB {r['reference']}" + (f" ({r['note']})" if r["note"] else ""),
                      file=out)
            else:
                print(f"    DIN 45672-2 {ch}: {r['note']}", file=out)
    for cls, chans in report.get("din45672_2_classes", {}).items():
        for ch, r in chans.items():
            print(f"DIN 45672-2 energy average {cls} {ch}: {r['passages']} passages, L_vE {r['l_ve_db']:.1f} dB "
                  f"{r['reference']}", file=out)
    for g, v in report.get("peak_vector_sum_mm_s", {}).items():
        print(f"peak vector sum {g}: {v:.3f} mm/s", file=out)


def main(argv=None) -> int:
    from railvib import archive  # many bags (folders, campaigns; processes or Dask): railvib/archive.py
    if archive.many_bags_requested(argv):
        return archive.main(argv)
    args = parse_args(build_parser(), argv)
    if isinstance(args, int):
        return args
    try:
        report = run(args, progress=sys.stderr)
    except (RecordError, ValueError) as exc:  # BagError and ConfigError are ValueErrors too
        print(f"railvib analyze: {str(exc).splitlines()[0] if str(exc) else type(exc).__name__}", file=sys.stderr)
        return 2
    for w in report["warnings"]:   # on stderr, and in --json's "warnings"
        print(f"railvib analyze: warning: {w}", file=sys.stderr)
    if args.json:
        print(json_out.dumps(report))
    else:
        print_table(report)
    return 0
