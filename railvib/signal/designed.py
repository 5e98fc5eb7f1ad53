"""Filter designs made once per process: every passage of every axis asks for the same
sections at the same rate, and designing them (scipy.signal) costs more than filtering a chunk."""
from __future__ import annotations

import functools


def designed_once(design):
    """Decorator: ``design(*args)`` (hashable arguments: rate [Hz], corners [Hz], options) computed
    once per arguments; each call returns its own copy of the array (scipy's sosfilt wants its
    sections writable, and a caller may change its copy)."""
    cached = functools.lru_cache(maxsize=256)(design)

    @functools.wraps(design)
    def once(*args, **kwargs):
        return cached(*args, **kwargs).copy()
    once.cache_info = cached.cache_info
    return once
