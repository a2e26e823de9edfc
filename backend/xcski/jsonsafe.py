"""Strict JSON for stored summaries and API answers: numpy scalars to Python, NaN/inf to null."""

from __future__ import annotations

import math
from typing import Any

import numpy as np


def jsonsafe(value: Any) -> Any:
    if isinstance(value, dict):
        return {str(k): jsonsafe(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [jsonsafe(v) for v in value]
    if isinstance(value, np.ndarray):
        return jsonsafe(value.tolist())
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value
