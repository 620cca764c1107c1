"""Strict JSON for every JSON the command line prints or writes: a non-finite float (NaN, ±inf)
becomes null at any depth, as in the store, so that every JSON parser reads the output."""
from __future__ import annotations

import json
import math
from typing import Any


def nulls_for_nonfinite(value: Any) -> Any:
    """``value`` with every non-finite float, in any nested dict, list or tuple, as None."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: nulls_for_nonfinite(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [nulls_for_nonfinite(v) for v in value]
    return value


def dumps(value: Any, **kwargs) -> str:
    """``json.dumps`` of ``value`` with non-finite floats as null (never ``NaN`` in the text)."""
    return json.dumps(nulls_for_nonfinite(value), allow_nan=False, **kwargs)
