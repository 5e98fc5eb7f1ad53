"""The ``railvib`` command line: one subcommand per job, parsing and printing only.

One module of this package per command family (``railvib.cli.analyze``, ``.bag``, ``.simulate``,
``.predict``, ``.invert``, ``.study``, ``.repair``, ``.report``, ``.msgs_json``, ``.run``) over the
core functions, which live in the core modules. Offline subcommands use only the core; those that
talk to ROS import the nodes lazily, so ``railvib analyze`` works without a ROS graph.
"""
from __future__ import annotations

import argparse
import math
import pathlib
import sys

ROOT = pathlib.Path(__file__).resolve().parents[2]


# ------------------------------------------------------------------------------------------------
# the argument types and parser every railvib command uses: bad input is one line naming the option


class HelpFormatter(argparse.HelpFormatter):
    """argparse's help, with " (default: X)" appended to an option whose help does not name its default
    (a default that is not None or False)."""

    def _get_help_string(self, action):
        text = action.help or ""
        if action.option_strings and action.default not in (None, False, argparse.SUPPRESS) \
                and "default" not in text.lower():
            text += " (default: %(default)s)"
        return text


class Parser(argparse.ArgumentParser):
    """argparse with a one-line error on stderr (``PROG: argument --x: expected ...``) and exit code 2;
    ``--help`` (exit 0) shows every option's default (HelpFormatter)."""

    def __init__(self, *args, **kwargs):
        kwargs.setdefault("formatter_class", HelpFormatter)
        super().__init__(*args, **kwargs)

    def error(self, message):
        self.exit(2, f"{self.prog}: {message} (see {self.prog} --help)\n")


def parse_args(ap: argparse.ArgumentParser, argv):
    """``ap.parse_args(argv)``, or the exit code (int) of a bad command line (2, its one-line error
    printed) or of ``--help`` (0): for a command's ``main`` to return."""
    try:
        return ap.parse_args(argv)
    except SystemExit as exc:
        return exc.code if isinstance(exc.code, int) else 2


def number(lo=None, hi=None, *, lo_open=True, hi_open=False, allow=(), integer=False):
    """argparse type: a finite number in the range lo..hi (open or closed ends as given; None: no
    bound), or one of the words ``allow`` (returned as text); ``integer``: an int."""
    def parse(text):
        if text in allow:
            return text
        try:
            x = int(text) if integer else float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected {'an integer' if integer else 'a number'}"
                                             f"{' or ' + ' / '.join(allow) if allow else ''}, got {text!r}") from None
        ok = math.isfinite(x) and (lo is None or (x > lo if lo_open else x >= lo)) and \
            (hi is None or (x < hi if hi_open else x <= hi))
        if not ok:
            if hi is None or lo is None:
                rng = (f"{'>' if lo_open else '>='} {lo:g}" if hi is None else f"{'<' if hi_open else '<='} {hi:g}"
                       ) if (lo, hi) != (None, None) else "finite"
            else:
                rng = f"in {'(' if lo_open else '['}{lo:g}, {hi:g}{')' if hi_open else ']'}"
            extra = f" or {' / '.join(allow)}" if allow else ""
            raise argparse.ArgumentTypeError(f"expected {'an integer' if integer else 'a number'} {rng}{extra}, "
                                             f"got {text}")
        return x
    return parse


#: a number > 0 (a rate [Hz], a duration [s], a speed, a length)
positive_float = number(0)
#: a number >= 0
nonnegative_float = number(0, lo_open=False)
#: a fraction in [0, 1]
fraction = number(0, 1, lo_open=False)
#: an integer >= 1 (workers, counts)
positive_int = number(0, integer=True)


def output_file(*suffixes):
    """argparse type: a file to write (``suffixes``: the endings allowed, e.g. ".png"); its folder is
    created (parents too), a directory or an unwritable folder is refused."""
    def parse(text):
        path = pathlib.Path(text)
        if path.is_dir():
            raise argparse.ArgumentTypeError(f"{text} is a directory: expected a file name")
        if suffixes and path.suffix.lower() not in suffixes:
            raise argparse.ArgumentTypeError(f"{text}: expected a file name ending in {' or '.join(suffixes)}")
        _make_folder(path.parent, text)
        return path
    return parse


def output_dir(text):
    """argparse type: a folder to write into, created (parents too) if missing; a file is refused."""
    path = pathlib.Path(text)
    if path.exists() and not path.is_dir():
        raise argparse.ArgumentTypeError(f"{text} is a file: expected a folder")
    _make_folder(path, text)
    return path


def _make_folder(folder: pathlib.Path, text: str):
    import os
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise argparse.ArgumentTypeError(f"{text}: cannot create the folder {folder}: {exc.strerror}") from None
    if not os.access(folder, os.W_OK | os.X_OK):
        raise argparse.ArgumentTypeError(f"{text}: the folder {folder} is not writable")


#: the figure formats --plot writes
PLOT_SUFFIXES = (".png", ".pdf", ".svg")


def _node_main(module: str, func: str = "main"):  # a command's module is imported only when it is called
    def run(argv) -> int:
        import importlib
        return getattr(importlib.import_module(module), func)(argv)
    return run


COMMANDS = {
    "demo": (_node_main("nodes.demo"), "the main job end to end: record → live nodes → alarms → analysis"),
    "analyze": (_node_main("railvib.cli.analyze"), "DIN 4150-3 / DIN 4150-2 / FTA metrics of a CSV, WAV or bag"),
    "msgs-json": (_node_main("railvib.cli.msgs_json"), "generate / check the JSON Schemas in msgs_json/"),
    "up": (_node_main("nodes.up"), "start a campaign's node graph (one process per node)"),
    "bag": (_node_main("railvib.cli.bag"), "info | recover | export of a recorded bag"),
    "play": (_node_main("nodes.player"), "republish a bag on its original topics (+ /clock)"),
    "simulate": (_node_main("railvib.cli.simulate"), "predicted wheel/rail forces of a vehicle over a defect"),
    "mobility": (_node_main("railvib.cli.predict", "mobility_main"), "transfer mobility M(f) from a drop-weight test record"),
    "predict": (_node_main("railvib.cli.predict", "predict_main"), "predicted receiver velocity: IDFT(M(f) · DFT(forces))"),
    "invert": (_node_main("railvib.cli.invert"), "the defect (height, type) that explains a recording's passages"),
    "study": (_node_main("railvib.cli.study"), "PPV/VdB/KB_Fmax over speeds × defect sizes × receivers"),
    "report": (_node_main("railvib.cli.report"), "the campaign report (HTML, optional PDF) of a bag or a folder of bags"),
    "repair": (_node_main("railvib.cli.repair"), "rank a line's repairs by exceedances and KB_FTr removed"),
    "announce": (_node_main("nodes.announce"), "announce a passage; the simulator answers with forces"),
    "echo": (_node_main("nodes.echo"), "print messages of railvib topics as JSON lines"),
    "run": (_node_main("railvib.cli.run"), "start one node (sensor_driver, comparator, simulator, recorder, view) without a campaign"),
    "view": (_node_main("nodes.view"), "the live view in the browser: metrics, alarms, passages, recorder, health"),
}


def main(argv=None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or argv[0] in ("-h", "--help") or argv[0] not in COMMANDS:
        out = sys.stdout if argv and argv[0] in ("-h", "--help") else sys.stderr
        width = max(len(c) for c in COMMANDS)
        print("usage: railvib COMMAND [ARGS...]  (railvib COMMAND --help for its options)\n\ncommands:", file=out)
        for name, (_, help_) in COMMANDS.items():
            print(f"  {name.ljust(width)}  {help_}", file=out)
        if out is sys.stdout:
            return 0
        print(f"railvib: unknown command {argv[0]!r}" if argv else "railvib: expected a command", file=sys.stderr)
        return 2
    func, _ = COMMANDS[argv[0]]
    try:
        return func(argv[1:]) or 0
    except BrokenPipeError:  # the reader went away (`railvib ... | head`): not an error of the command
        import os
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    except OSError as exc:  # a file the command could not read or write (disk full, permissions ...)
        if exc.filename is None:
            raise
        print(f"railvib {argv[0]}: {exc.filename}: {exc.strerror or exc}", file=sys.stderr)
        return 2

