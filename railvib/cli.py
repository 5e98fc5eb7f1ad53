"""The ``railvib`` command line: one subcommand per job.

Offline subcommands use only the core; those that talk to ROS import the nodes
lazily, so ``railvib analyze`` works without a ROS graph.
"""
from __future__ import annotations

import argparse
import pathlib
import sys

ROOT = pathlib.Path(__file__).resolve().parents[1]


def _msgs_json(argv) -> int:
    from railvib.io import msg_schema
    ap = argparse.ArgumentParser(prog="railvib msgs-json",
                                 description="Generate or check msgs_json/ from the .msg files.")
    ap.add_argument("--write", action="store_true", help="rewrite msgs_json/")
    ap.add_argument("--dir", type=pathlib.Path, default=ROOT / "msgs_json")
    args = ap.parse_args(argv)
    if args.write:
        for path in msg_schema.write_schemas(args.dir):
            print(path)
        return 0
    problems = msg_schema.check_schemas(args.dir)
    for p in problems:
        print(f"msgs_json: {p}", file=sys.stderr)
    if problems:
        print("run: ./run railvib msgs-json --write", file=sys.stderr)
    return 1 if problems else 0


def _node_main(module: str):  # also used for core modules: imported only when called
    def run(argv) -> int:
        import importlib
        return importlib.import_module(module).main(argv)
    return run


def _mobility(argv):
    from railvib.prediction.cli import mobility_main
    return mobility_main(argv)


def _predict(argv):
    from railvib.prediction.cli import predict_main
    return predict_main(argv)


COMMANDS = {
    "demo": (_node_main("nodes.demo"), "the main job end to end: record → live nodes → alarms → analysis"),
    "analyze": (_node_main("railvib.analyze"), "DIN 4150-3 / DIN 4150-2 / FTA metrics of a CSV, WAV or bag"),
    "msgs-json": (_msgs_json, "generate / check the JSON Schemas in msgs_json/"),
    "up": (_node_main("nodes.up"), "start a campaign's node graph (one process per node)"),
    "bag": (_node_main("railvib.bag_cli"), "info | recover | export of a recorded bag"),
    "play": (_node_main("nodes.player"), "republish a bag on its original topics (+ /clock)"),
    "simulate": (_node_main("railvib.physics.cli"), "predicted wheel/rail forces of a vehicle over a defect"),
    "mobility": (_mobility, "transfer mobility M(f) from a drop-weight test record"),
    "predict": (_predict, "predicted receiver velocity: IDFT(M(f) · DFT(forces))"),
    "invert": (_node_main("railvib.prediction.invert_cli"), "the defect (height, type) that explains a recording's passages"),
    "study": (_node_main("railvib.prediction.study"), "PPV/VdB/KB_Fmax over speeds × defect sizes × receivers"),
    "repair": (_node_main("railvib.prediction.repair"), "rank a line's repairs by exceedances and KB_FTr removed"),
    "announce": (_node_main("nodes.announce"), "announce a passage; the simulator answers with forces"),
    "echo": (_node_main("nodes.echo"), "print messages of railvib topics as JSON lines"),
}


def main(argv=None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or argv[0] in ("-h", "--help") or argv[0] not in COMMANDS:
        width = max(len(c) for c in COMMANDS)
        print("usage: railvib COMMAND [ARGS...]\n\ncommands:", file=sys.stderr if argv else sys.stdout)
        for name, (_, help_) in COMMANDS.items():
            print(f"  {name.ljust(width)}  {help_}", file=sys.stderr if argv else sys.stdout)
        if argv and argv[0] not in ("-h", "--help"):
            print(f"railvib: unknown command {argv[0]!r}", file=sys.stderr)
            return 2
        return 0
    func, _ = COMMANDS[argv[0]]
    try:
        return func(argv[1:]) or 0
    except BrokenPipeError:  # the reader went away (`railvib ... | head`): not an error of the command
        import os
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0


if __name__ == "__main__":
    sys.exit(main())
