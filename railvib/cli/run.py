"""``railvib run NODE [--name NAME] [--param KEY=VALUE ...]``: one node in the foreground, without a
campaign file.

The parameters are validated exactly as a campaign's node parameters are (railvib.campaign
.load_campaign against railvib.node_specs): an unknown key or a bad value is one line naming
``--param KEY``, exit code 2, and nothing starts. Paths (``*_file``, ``*_files``) are relative to the
current folder. The node gets the ROS domain and discovery range of the environment
(``ROS_DOMAIN_ID``, default 0; ``ROS_AUTOMATIC_DISCOVERY_RANGE``, default LOCALHOST), as
``railvib up`` does for a campaign that sets none. Ctrl-C stops it.
"""
from __future__ import annotations

import os
import pathlib
import re
import subprocess
import sys
import tempfile

from railvib.cli import Parser, parse_args
from railvib.node_specs import NODE_MODULES, NODE_PARAMETERS


def build_parser() -> Parser:
    ap = Parser(prog="railvib run", description=__doc__.split("\n\n")[0].split(": ", 1)[1].replace("\n", " "))
    ap.add_argument("node", choices=sorted(NODE_MODULES), help="the node type to start")
    ap.add_argument("--name", default=None, help="the ROS node name (default: the node type)")
    ap.add_argument("--param", action="append", default=[], metavar="KEY=VALUE",
                    help="a node parameter (repeatable), as in a campaign's params: numbers, true/false, "
                         "lists as a,b or [a, b] (railvib run NODE --list shows them; default: none, the node's defaults)")
    ap.add_argument("--list", action="store_true", help="print the node's parameters (type, default, meaning)")
    return ap


def parse_params(node: str, items) -> dict:
    """``KEY=VALUE`` texts → the params mapping of a campaign node: a value is read as YAML (a number,
    true/false), except for a string parameter (the text as given) and a list one (``a,b`` or
    ``[a, b]``); relative paths of ``*_file``/``*_files`` made absolute (from the current folder)."""
    import yaml
    spec = NODE_PARAMETERS[node]
    out = {}
    for item in items:
        key, sep, text = item.partition("=")
        key = key.strip()
        if not sep or not key:
            raise ValueError(f"--param {item!r}: expected KEY=VALUE")
        if key in out:
            raise ValueError(f"--param {key}: given twice")
        if "\x00" in item:
            raise ValueError(f"--param {key!r}: expected text without NUL bytes")
        typ = spec.get(key, (None,))[0]
        if typ is str:
            value = text
        elif typ is list and not text.strip().startswith("["):
            value = [x.strip() for x in text.split(",") if x.strip()]
        else:
            try:
                value = yaml.safe_load(text) if text.strip() else ""
            except yaml.YAMLError:
                value = text
        if key.endswith("_file") and isinstance(value, str) and value:
            value = str(pathlib.Path(value).resolve())
        elif key.endswith("_files") and isinstance(value, list):
            value = [str(pathlib.Path(v).resolve()) if isinstance(v, str) else v for v in value]
        out[key] = value
    return out


def validate(node: str, name: str, params: dict):
    """The campaign of this one node (railvib.campaign.Campaign), validated by load_campaign; a
    ValueError naming ``--param KEY`` (or ``--name``) if it is refused."""
    import yaml
    from railvib.campaign import load_campaign
    from railvib.config import ConfigError
    with tempfile.TemporaryDirectory() as tmp:
        path = pathlib.Path(tmp) / "run.yaml"
        path.write_text(yaml.safe_dump({"campaign": "run", "nodes": [{"name": name, "node": node,
                                                                       "params": params}]}))
        try:
            return load_campaign(path)
        except ConfigError as exc:
            if exc.path != str(path):      # a file a parameter names (e.g. the sensors file): as it is
                raise ValueError(str(exc).splitlines()[0]) from None
            field = exc.field or ""
            m = re.match(r"^nodes\[0\]\.params\.([^.\[]+)(.*)$", field)
            detail = str(exc).split(": expected ", 1)[1] if ": expected " in str(exc) else str(exc)
            if m or field.endswith(".name"):
                what = f"--param {m.group(1)}{m.group(2)}" if m else "--name"
                raise ValueError(f"{what}: expected {detail}".splitlines()[0]) from None
            # a check over several parameters (e.g. the comparator's DIN classes): the ones given
            given = " ".join(f"{k}={v}" for k, v in params.items())
            raise ValueError(f"--param {given}: {detail}".splitlines()[0]) from None


def main(argv=None) -> int:
    args = parse_args(build_parser(), argv)
    if isinstance(args, int):
        return args
    spec = NODE_PARAMETERS[args.node]
    if args.list:
        for key, (typ, default, doc) in spec.items():
            shown = "required" if default is None else f"default {default!r}"
            print(f"{key} ({typ.__name__}, {shown}): {doc}")
        return 0
    try:
        camp = validate(args.node, args.name or args.node, parse_params(args.node, args.param))
    except ValueError as exc:
        print(f"railvib run {args.node}: {exc}", file=sys.stderr)
        return 2
    import yaml
    node = camp.nodes[0]
    env = dict(os.environ, **camp.ros_environment(os.environ))
    with tempfile.TemporaryDirectory() as tmp:
        params_file = pathlib.Path(tmp) / f"{node.name}.yaml"
        params_file.write_text(yaml.safe_dump({"/**": {"ros__parameters": node.params}}))
        print(f"railvib run: {node.node} as {node.name} on ROS domain {env['ROS_DOMAIN_ID']} "
              f"(discovery {env['ROS_AUTOMATIC_DISCOVERY_RANGE']}); Ctrl-C stops it", file=sys.stderr)
        # its own session: a Ctrl-C reaches this process only, which passes it on once (as railvib up)
        proc = subprocess.Popen([sys.executable, "-m", node.module, "--ros-args", "-r", f"__node:={node.name}",
                                 "--params-file", str(params_file)], env=env, start_new_session=True)
        return _wait(proc)


def _wait(proc) -> int:
    """The node's exit code; SIGINT or SIGTERM here stops it: SIGINT, then SIGTERM after 10 s, then SIGKILL."""
    import signal
    stopping = []

    def on_signal(_sig, _frame):
        stopping.append(True)
    old = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        while proc.poll() is None and not stopping:
            try:
                proc.wait(0.2)
            except subprocess.TimeoutExpired:
                pass
        for sig, wait_s in ((signal.SIGINT, 10.0), (signal.SIGTERM, 5.0), (signal.SIGKILL, 5.0)):
            if proc.poll() is not None:
                break
            proc.send_signal(sig)
            try:
                proc.wait(wait_s)
            except subprocess.TimeoutExpired:
                pass
        return proc.wait()
    finally:
        for s, h in old.items():
            signal.signal(s, h)
