"""Every option of every ``railvib`` command explains itself: ``railvib CMD --help`` (and ``railvib bag
info|recover|export --help``) is walked in this process; the parser that printed the help is
inspected. The rule, checked on the help text as printed:

* every option and positional has a non-empty help text;
* an option with a default (not None, not False) shows it: its help says "default";
* a numeric option (type int, float or railvib.cli.number(...)) names its unit in brackets,
  ``[s]``, ``[Hz]``, ``[mm/s]``, or ``[-]`` for a dimensionless number.
"""
from __future__ import annotations

import argparse
import re

import pytest

from railvib.cli import COMMANDS, main

SUBCOMMANDS = {"bag": ["info", "recover", "export"]}
WALK = [[c] for c in COMMANDS] + [[c, s] for c, subs in SUBCOMMANDS.items() for s in subs]
UNIT = re.compile(r"\[[^\]\s][^\]]*\]")


def _is_numeric(action) -> bool:
    t = action.type
    return t in (int, float) or "number.<locals>" in getattr(t, "__qualname__", "")


def _help_parser(argv, monkeypatch, capsys):
    """(exit code, the parser whose --help was printed, stdout) of ``railvib ARGV --help``."""
    seen = []
    orig = argparse.ArgumentParser.print_help

    def spy(self, file=None):
        seen.append(self)
        return orig(self, file)
    monkeypatch.setattr(argparse.ArgumentParser, "print_help", spy)
    try:
        rc = main([*argv, "--help"])
    except SystemExit as exc:
        rc = exc.code
    return rc, (seen[-1] if seen else None), capsys.readouterr().out


def problems_of(parser: argparse.ArgumentParser) -> list[str]:
    """The options of ``parser`` that break the rule above, one text each."""
    out = []
    fmt = parser._get_formatter()
    for a in parser._actions:
        if isinstance(a, (argparse._HelpAction, argparse._SubParsersAction)):
            continue
        name = a.option_strings[-1] if a.option_strings else a.dest
        text = fmt._expand_help(a) if a.help not in (None, argparse.SUPPRESS) else ""
        if not text.strip():
            out.append(f"{name}: no help text")
            continue
        if a.default not in (None, False, argparse.SUPPRESS) and a.option_strings and "default" not in text.lower():
            out.append(f"{name}: default {a.default!r} not shown in {text!r}")
        if _is_numeric(a) and not UNIT.search(text):
            out.append(f"{name}: numeric, no [unit] or [-] in {text!r}")
    return out


@pytest.mark.parametrize("argv", WALK, ids=[" ".join(w) for w in WALK])
def test_every_option_has_help_with_unit_and_default(argv, monkeypatch, capsys):
    rc, parser, out = _help_parser(argv, monkeypatch, capsys)
    assert rc == 0, f"railvib {' '.join(argv)} --help exited {rc}"
    assert parser is not None and out.strip(), f"railvib {' '.join(argv)} --help printed no help"
    assert parser.prog.split() == ["railvib", *argv] or parser.prog.endswith(argv[-1]), parser.prog
    assert problems_of(parser) == []


def test_the_rule_catches_an_option_without_help_unit_or_default():
    """The checker itself: a parser built with each fault is named for each (the test can fail)."""
    from railvib.cli import Parser, positive_float
    for cls, faults in ((argparse.ArgumentParser, ["--a", "--b", "--c"]), (Parser, ["--a", "--b"])):
        ap = cls(prog="x")
        ap.add_argument("--a")
        ap.add_argument("--b", type=positive_float, help="a duration")
        ap.add_argument("--c", default="x", help="a word")   # Parser appends " (default: x)"
        ap.add_argument("--ok", type=float, default=2.0, help="a time [s] (default 2)")
        got = problems_of(ap)
        assert [g.split(":")[0] for g in got] == faults, got
    assert "a word (default: x)" in " ".join(ap.format_help().split())


def test_railvib_alone_lists_the_commands_and_exits_2(capsys):
    assert main([]) == 2
    err = capsys.readouterr().err
    assert all(c in err for c in COMMANDS) and "expected a command" in err
