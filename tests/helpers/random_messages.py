"""Build a message with every field filled with random values, walking the .msg spec.

Independent of the code under test's converters: values come from the spec's
types and a seeded generator, strings include non-ASCII characters.
"""
import random

from railvib.io.msg_schema import load_spec
from nodes.ros_util import message_class

_INT = {"byte": (0, 255), "char": (0, 127), "octet": (0, 255), "int8": (-128, 127), "uint8": (0, 255),
        "int16": (-2**15, 2**15 - 1), "uint16": (0, 2**16 - 1), "int32": (-2**31, 2**31 - 1),
        "uint32": (0, 2**32 - 1), "int64": (-2**63, 2**63 - 1), "uint64": (0, 2**64 - 1)}


def random_message(type_name, rng: random.Random):
    spec = load_spec(type_name)
    cls = message_class(type_name)
    msg = cls()
    for field in spec.fields:
        t = field.type
        n = rng.randint(1, 4) if t.is_array and t.array_size is None else (t.array_size or 1)
        if t.is_primitive_type():
            values = [_primitive(t.type, rng, type_name, field.name) for _ in range(n)]
        else:
            values = [random_message(f"{t.pkg_name}/msg/{t.type}", rng) for _ in range(n)]
        if t.is_array and t.type in ("float32", "float64"):
            values = [_primitive(t.type, rng, type_name, field.name) for _ in range(rng.randint(1, 300))]
        setattr(msg, field.name, values if t.is_array else values[0])
    return msg


def _primitive(type_str, rng, type_name, field_name):
    if type_str == "float32":
        import numpy as np
        return float(np.float32(rng.uniform(-1e3, 1e3)))
    if type_str == "float64":
        return rng.uniform(-1e6, 1e6)
    if type_str == "bool":
        return rng.random() < 0.5
    if type_str == "string":
        return rng.choice(["", "z", "geophone_1", "Größe ±5 mm/s", "line 2, foundation"]) + str(rng.randint(0, 99))
    if type_str in ("byte", "octet"):
        return bytes([rng.randint(0, 255)])
    if field_name == "nanosec":
        return rng.randint(0, 999_999_999)
    lo, hi = _INT[type_str]
    return rng.randint(lo, hi)
