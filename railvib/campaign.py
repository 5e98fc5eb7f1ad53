"""Campaign files (config/campaigns/*.yaml): which nodes run, with which parameters.

    campaign: tram_line_4_km12      # name: bags/<campaign>/..., passage ids
    nodes:
      - name: daq1                  # ROS node name (unique)
        node: sensor_driver         # one of railvib.node_specs.NODE_PARAMETERS
        restart: true               # restart after a crash (default true)
        params: {sensors_file: ../sensors/site_a.yaml}

Validated on load against the nodes' parameter specs; errors name the file and the field.
"""
from __future__ import annotations

import pathlib
import re
from dataclasses import dataclass

from railvib.config import ConfigError, Fields, load_yaml
from railvib.node_specs import NODE_MODULES, NODE_PARAMETERS

_NAME = re.compile(r"^[A-Za-z][A-Za-z0-9_]*$")


@dataclass(frozen=True)
class NodeSpec:
    name: str
    node: str
    module: str
    restart: bool
    params: dict


@dataclass(frozen=True)
class Campaign:
    path: str
    name: str
    nodes: tuple


_TYPE_NAMES = {str: "a string", int: "an integer", float: "a number", bool: "true or false",
               list: "a list of strings"}


def _check_param(path, field, typ, value):
    ok = (isinstance(value, typ) and not (typ is int and isinstance(value, bool))) or (
        typ is float and isinstance(value, int) and not isinstance(value, bool))
    if typ is list:
        ok = isinstance(value, list) and all(isinstance(x, str) for x in value)
    if not ok:
        raise ConfigError(path, field, _TYPE_NAMES[typ], value, has_got=True)
    return float(value) if typ is float else value


def load_campaign(path) -> Campaign:
    path = pathlib.Path(path)
    top = Fields(load_yaml(path), path)
    top.reject_unknown(("campaign", "description", "nodes"))
    name = top.string("campaign")
    if not _NAME.match(name):
        raise ConfigError(path, "campaign", "a name of letters, digits and '_'", name, has_got=True)
    nodes, seen = [], set()
    items = top.items("nodes")
    if not items:
        raise ConfigError(path, "nodes", "at least one node")
    for n in items:
        n.reject_unknown(("name", "node", "restart", "params"))
        kind = n.string("node", choices=NODE_PARAMETERS)
        nname = n.string("name", kind)
        if not _NAME.match(nname):
            raise ConfigError(path, n.name("name"), "a ROS node name (letters, digits, '_')", nname, has_got=True)
        if nname in seen:
            raise ConfigError(path, n.name("name"), "a node name used once", nname, has_got=True)
        seen.add(nname)
        spec = NODE_PARAMETERS[kind]
        p = n.mapping("params", {})
        p.reject_unknown(spec)
        params = {}
        for key, (typ, default, _doc) in spec.items():
            if key in p.data:
                val = _check_param(path, p.name(key), typ, p.data[key])
                if key.endswith("_file"):
                    fp = pathlib.Path(val)
                    fp = fp if fp.is_absolute() else (path.parent / fp).resolve()
                    if not fp.is_file():
                        raise ConfigError(path, p.name(key), "an existing file", val, has_got=True)
                    val = str(fp)
                params[key] = val
            elif default is None:
                raise ConfigError(path, p.name(key), f"this parameter ({_doc}; missing)")
        _check_node(path, p, kind, params)
        nodes.append(NodeSpec(nname, kind, NODE_MODULES[kind], n.boolean("restart", True), params))
    return Campaign(str(path), name, tuple(nodes))


def _check_node(path, p: Fields, kind: str, params: dict) -> None:
    """What a node would refuse at start, found before anything starts: the sensors file, the
    vehicle, track, speed and site of the simulator, the DIN classes of the comparator."""
    if kind == "sensor_driver":
        from railvib.acquisition.config import load_device_config
        load_device_config(params["sensors_file"])  # ConfigError names that file and its field
    elif kind == "simulator":
        from railvib.physics import load_track, load_vehicle
        for key, loader in (("vehicle", load_vehicle), ("track", load_track)):
            if key in params:
                try:
                    loader(params[key])
                except ConfigError:
                    raise
                except (ValueError, OSError) as exc:
                    raise ConfigError(path, p.name(key), str(exc)) from None
        if "speed_kmh" in params and not (0 < params["speed_kmh"] <= 360):
            raise ConfigError(path, p.name("speed_kmh"), "a speed in (0, 360] km/h", params["speed_kmh"], has_got=True)
        if params.get("site_file"):
            from railvib.prediction.site import load_site
            load_site(params["site_file"])
    elif kind == "comparator":
        if params.get("site_file"):
            from railvib.prediction.site import load_site
            load_site(params["site_file"])
        from railvib.evaluation import EvaluationSettings
        try:
            EvaluationSettings(**{k: params[k] for k in ("line", "location", "duration", "area", "period", "source")
                                  if k in params})
        except ValueError as exc:
            raise ConfigError(path, p.prefix, str(exc)) from None
