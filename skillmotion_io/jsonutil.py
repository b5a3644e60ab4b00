"""JSON helpers: numpy scalars and NaN break JSON attributes, so convert first."""

from __future__ import annotations

import math
from typing import Any

import numpy as np


def to_jsonable(value: Any) -> Any:
    """Recursively turn numpy values into plain JSON types; non-finite floats become None.

    Zarr attributes and MCAP metadata are JSON: a numpy float or a NaN in them
    either fails to serialise or produces non-standard JSON that other readers reject.
    """
    if value is None or isinstance(value, (bool, str, int)):
        return value
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, np.generic):
        return to_jsonable(value.item())
    if isinstance(value, np.ndarray):
        return to_jsonable(value.tolist())
    if isinstance(value, dict):
        return {str(k): to_jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [to_jsonable(v) for v in value]
    return str(value)
