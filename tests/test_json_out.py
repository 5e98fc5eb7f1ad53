"""JSON output: NaN and ±inf are null (RFC 8259 has neither), numpy values plain numbers."""
import json
import math

import numpy as np
import pytest

from railvib.io.json_out import dumps, json_ready


def strict(text):
    """json.loads that refuses NaN/Infinity, as any other JSON reader does."""
    def refuse(name):
        raise ValueError(f"{name} is not JSON")
    return json.loads(text, parse_constant=refuse)


def test_non_finite_values_become_null_everywhere():
    obj = {"a": math.nan, "b": [1.0, math.inf, {"c": -math.inf}], "d": (np.float64("nan"), np.float32(2.5)),
           "e": np.array([1.0, np.nan]), "f": np.int64(3), "g": "NaN", "h": None, "i": True}
    out = strict(dumps(obj))
    assert out == {"a": None, "b": [1.0, None, {"c": None}], "d": [None, 2.5], "e": [1.0, None], "f": 3,
                   "g": "NaN", "h": None, "i": True}
    assert json_ready(1.5) == 1.5 and isinstance(json_ready(np.float64(1.5)), float)


def test_an_object_json_cannot_hold_raises():
    with pytest.raises(TypeError):
        dumps({"x": object()})
