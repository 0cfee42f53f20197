"""JSON-safe conversion of results (numpy scalars and arrays, non-finite floats as strings)."""

import math

import numpy as np

__all__ = ["jsonable"]


def jsonable(obj):
    """Plain Python objects for ``json.dumps``: arrays → lists, numpy scalars → Python numbers,
    non-finite floats → ``"inf"``, ``"-inf"``, ``"nan"`` (JSON has no such numbers)."""
    if isinstance(obj, dict):
        return {str(k): jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return jsonable(obj.tolist())
    if isinstance(obj, (np.bool_, bool)):
        return bool(obj)
    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, (np.floating, float)):
        v = float(obj)
        return v if math.isfinite(v) else ("inf" if v > 0 else "-inf" if v < 0 else "nan")
    return obj
