"""JSON Schema (draft 2020-12) and JSON form of ROS 2 messages, from their ``.msg`` files.

The ``.msg`` files are the single source of truth; ``msgs_json/`` holds one
schema per published message, written by :func:`write_schemas` and checked by
the test suite. Field comments (with their units) become descriptions, nested
types are resolved into ``$defs``, constants are listed under ``x-ros-constants``.

JSON form of a message (:func:`to_json`): an object per message, field names as
in the ``.msg``; floats that are NaN or infinite become ``null``;
``builtin_interfaces/Time`` stays ``{"sec", "nanosec"}``.
Parsing uses ``rosidl_adapter`` (the ROS 2 reference parser), not rclpy.
"""
from __future__ import annotations

import array
import dataclasses
import json
import math
import os
import pathlib
from typing import Any, Iterable

from rosidl_adapter.parser import MessageSpecification, parse_message_file

#: Messages railvib publishes: its own, plus the standard ones on /diagnostics and /clock.
PUBLISHED_TYPES = (
    "railvib_msgs/msg/VibrationChunk",
    "railvib_msgs/msg/WheelRailForce",
    "railvib_msgs/msg/VibrationMetrics",
    "railvib_msgs/msg/VibrationAlarm",
    "railvib_msgs/msg/PassageEvent",
    "railvib_msgs/msg/VibrationPreview",
    "railvib_msgs/msg/AssessmentPeriod",
    "diagnostic_msgs/msg/DiagnosticArray",
    "rosgraph_msgs/msg/Clock",
)

_INT_RANGES = {
    "byte": (0, 255), "char": (0, 255), "octet": (0, 255),
    "int8": (-2**7, 2**7 - 1), "uint8": (0, 2**8 - 1),
    "int16": (-2**15, 2**15 - 1), "uint16": (0, 2**16 - 1),
    "int32": (-2**31, 2**31 - 1), "uint32": (0, 2**32 - 1),
    "int64": (-2**63, 2**63 - 1), "uint64": (0, 2**64 - 1),
}
_FLOATS = {"float32", "float64"}


def msg_search_path() -> list[pathlib.Path]:
    """Folders holding ``<pkg>/msg/<Name>.msg``: the repo's ros_ws/src, then AMENT_PREFIX_PATH shares."""
    root = pathlib.Path(__file__).resolve().parents[2]
    paths = [root / "ros_ws" / "src"]
    for prefix in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep):
        if prefix:
            paths.append(pathlib.Path(prefix) / "share")
    return paths


def find_msg_file(type_name: str, search: Iterable[pathlib.Path] | None = None) -> pathlib.Path:
    """Path of the ``.msg`` file of ``pkg/msg/Name`` (or ``pkg/Name``)."""
    pkg, name = _split(type_name)
    for base in (search or msg_search_path()):
        cand = pathlib.Path(base) / pkg / "msg" / f"{name}.msg"
        if cand.is_file():
            return cand
    raise FileNotFoundError(f"no .msg file for {type_name} on the search path")


def load_spec(type_name: str, search=None) -> MessageSpecification:
    pkg, _ = _split(type_name)
    return parse_message_file(pkg, str(find_msg_file(type_name, search)))


def _split(type_name: str) -> tuple[str, str]:
    parts = type_name.split("/")
    if len(parts) == 3 and parts[1] == "msg":
        return parts[0], parts[2]
    if len(parts) == 2:
        return parts[0], parts[1]
    raise ValueError(f"not a message type name: {type_name!r}")


def _full(pkg: str, name: str) -> str:
    return f"{pkg}/msg/{name}"


def _comment(annotations: dict) -> str:
    return " ".join(c.strip() for c in annotations.get("comment", []) if c.strip())


def _primitive_schema(type_str: str, string_upper_bound=None) -> dict:
    if type_str in _FLOATS:
        return {"type": ["number", "null"]}
    if type_str == "bool":
        return {"type": "boolean"}
    if type_str in ("string", "wstring"):
        out: dict[str, Any] = {"type": "string"}
        if string_upper_bound:
            out["maxLength"] = string_upper_bound
        return out
    lo, hi = _INT_RANGES[type_str]
    return {"type": "integer", "minimum": lo, "maximum": hi}


def schema_for(type_name: str, search=None) -> dict:
    """The JSON Schema of one message type, nested types in ``$defs``."""
    defs: dict[str, dict] = {}
    top = _object_schema(type_name, search, defs, is_top=True)
    pkg, name = _split(type_name)
    schema = {
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "$id": f"https://railvib.org/msgs_json/{pkg}/{name}.schema.json",
        "title": _full(pkg, name),
        **top,
    }
    if defs:
        schema["$defs"] = dict(sorted(defs.items()))
    return schema


def _object_schema(type_name, search, defs, is_top=False) -> dict:
    spec = load_spec(type_name, search)
    props = {}
    for field in spec.fields:
        t = field.type
        if t.is_primitive_type():
            item = _primitive_schema(t.type, t.string_upper_bound)
        else:
            nested = _full(t.pkg_name, t.type)
            key = nested.replace("/", ".")
            if key not in defs:
                defs[key] = {}  # reserve against recursion
                defs[key] = {"title": nested, **_object_schema(nested, search, defs)}
            item = {"$ref": f"#/$defs/{key}"}
        if t.is_array:
            arr: dict[str, Any] = {"type": "array", "items": item}
            if t.array_size is not None:
                arr["maxItems"] = t.array_size
                if not t.is_upper_bound:
                    arr["minItems"] = t.array_size
            item = arr
        desc = _comment(field.annotations)
        unit = field.annotations.get("unit")  # rosidl_adapter moves a trailing "[unit]" here
        if unit:
            desc = f"{desc} [{unit}]" if desc else f"[{unit}]"
            item = {"x-unit": unit, **item}
        if desc:
            item = {"description": desc, **item}
        props[field.name] = item
    out: dict[str, Any] = {}
    desc = _comment(spec.annotations)
    if desc:
        out["description"] = desc
    out.update({
        "type": "object",
        "properties": props,
        "required": [f.name for f in spec.fields],
        "additionalProperties": False,
    })
    if spec.constants:
        out["x-ros-constants"] = {c.name: c.value for c in spec.constants}
    return out


def schema_filename(type_name: str) -> str:
    pkg, name = _split(type_name)
    return f"{pkg}.{name}.schema.json"


def render_schemas(types=PUBLISHED_TYPES, search=None) -> dict[str, str]:
    """File name -> file text of every schema (deterministic, so that it can be diffed)."""
    return {schema_filename(t): json.dumps(schema_for(t, search), indent=2, sort_keys=False) + "\n"
            for t in types}


def write_schemas(out_dir: pathlib.Path, types=PUBLISHED_TYPES) -> list[pathlib.Path]:
    out_dir = pathlib.Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    written = []
    for fname, text in render_schemas(types).items():
        path = out_dir / fname
        path.write_text(text)
        written.append(path)
    return written


def check_schemas(out_dir: pathlib.Path, types=PUBLISHED_TYPES) -> list[str]:
    """Names of schema files in ``out_dir`` that are missing, stale or extra (empty list = in sync)."""
    out_dir = pathlib.Path(out_dir)
    want = render_schemas(types)
    problems = []
    for fname, text in want.items():
        path = out_dir / fname
        if not path.is_file():
            problems.append(f"{fname}: missing")
        elif path.read_text() != text:
            problems.append(f"{fname}: out of date")
    for path in out_dir.glob("*.schema.json"):
        if path.name not in want:
            problems.append(f"{path.name}: not generated from any .msg")
    return problems


# ---------------------------------------------------------------------------------------------
# JSON form of message objects (rclpy messages or rosbags dataclasses: both expose attributes)

def to_json(msg: Any, type_name: str, search=None, _cache: dict | None = None) -> dict:
    """Convert a message object to its JSON form (see module docstring)."""
    cache = _cache if _cache is not None else _SPEC_CACHE
    spec = cache.get(type_name)
    if spec is None:
        try:
            spec = cache[type_name] = load_spec(type_name, search)
        except FileNotFoundError:  # a type with no .msg here (decoded from a bag's own schema)
            return _json_from_fields(msg)
    out = {}
    for field in spec.fields:
        t = field.type
        value = getattr(msg, field.name)
        if t.is_primitive_type():
            conv = _json_primitive
            args = (t.type,)
        else:
            conv = to_json
            args = (_full(t.pkg_name, t.type), search, cache)
        if t.is_array:
            out[field.name] = [conv(v, *args) for v in value]
        else:
            out[field.name] = conv(value, *args)
    return out


_SPEC_CACHE: dict[str, MessageSpecification] = {}


def _json_from_fields(value):
    """JSON form of a message from its own fields (rosbags dataclass or rclpy message), the same
    form as :func:`to_json`, for types whose ``.msg`` is not installed here."""
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return {f.name: _json_from_fields(getattr(value, f.name)) for f in dataclasses.fields(value)
                if not f.name.startswith("__")}  # rosbags' __msgtype__
    fields = getattr(value, "get_fields_and_field_types", None)
    if fields is not None:
        return {name: _json_from_fields(getattr(value, name)) for name in fields()}
    if isinstance(value, (bytes, bytearray)):
        return value[0] if len(value) == 1 else list(value)
    if hasattr(value, "tolist"):  # numpy arrays and scalars
        value = value.tolist()
    if isinstance(value, (list, tuple, array.array)):
        return [_json_from_fields(v) for v in value]
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, (bool, int, str)) or value is None:
        return value
    return str(value)


def _json_primitive(value, type_str):
    if type_str in _FLOATS:
        value = float(value)
        return value if math.isfinite(value) else None
    if type_str == "bool":
        return bool(value)
    if type_str in ("string", "wstring"):
        return str(value)
    if isinstance(value, (bytes, bytearray)):
        return value[0]
    return int(value)


def message_definition_text(type_name: str, search=None) -> str:
    """The ``ros2msg`` definition of a type with the full text of every nested type.

    The format rosbag2 and the MCAP ros2 profile use: the type's own .msg text, then for each
    dependency (depth first, once each) a line of 80 ``=``, ``MSG: pkg/Name`` and its text.
    """
    pkg, name = _split(type_name)
    parts = [find_msg_file(type_name, search).read_text().rstrip("\n")]
    seen: set[str] = set()
    order: list[str] = []

    def walk(tn):
        for field in load_spec(tn, search).fields:
            t = field.type
            if t.is_primitive_type():
                continue
            dep = f"{t.pkg_name}/{t.type}"
            if dep not in seen:
                seen.add(dep)
                order.append(dep)
                walk(_full(t.pkg_name, t.type))
    walk(type_name)
    for dep in order:
        p, n = dep.split("/")
        text = find_msg_file(_full(p, n), search).read_text().rstrip("\n")
        parts.append("=" * 80 + f"\nMSG: {dep}\n{text}")
    return "\n".join(parts) + "\n"
