"""JSON for people and programs: NaN and ±inf become ``null`` (JSON has neither), numpy scalars plain numbers."""
from __future__ import annotations

import json
import math

import numpy as np


def json_ready(obj):
    """``obj`` with every non-finite float replaced by None, numpy scalars and arrays as Python values."""
    if isinstance(obj, dict):
        return {k: json_ready(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [json_ready(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return json_ready(obj.tolist())
    if isinstance(obj, np.generic):
        obj = obj.item()
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj


def dumps(obj, **kw) -> str:
    """``json.dumps`` of :func:`json_ready` (obj); a value JSON cannot hold raises instead of printing ``NaN``."""
    return json.dumps(json_ready(obj), allow_nan=False, **kw)
