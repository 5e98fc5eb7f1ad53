"""``railvib msgs-json [--write]``: generate or check msgs_json/ from the .msg files."""
from __future__ import annotations

import pathlib
import sys

from railvib.cli import ROOT, Parser, parse_args


def build_parser() -> Parser:
    ap = Parser(prog="railvib msgs-json", description="Generate or check msgs_json/ from the .msg files.")
    ap.add_argument("--write", action="store_true", help="rewrite msgs_json/ (default: only check it)")
    ap.add_argument("--dir", type=pathlib.Path, default=ROOT / "msgs_json",
                    help="the schema folder (default: msgs_json/ of the repository)")
    return ap


def main(argv=None) -> int:
    from railvib.io import msg_schema
    args = parse_args(build_parser(), argv)
    if isinstance(args, int):
        return args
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
