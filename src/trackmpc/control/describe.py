"""A JSON-ready description of a controller for run metadata (:func:`describe`)."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

__all__ = ["describe"]


def describe(controller: Any) -> dict[str, Any]:
    """JSON-ready description of a controller for run metadata: name, class, configuration."""
    from dataclasses import asdict, is_dataclass

    config = getattr(controller, "config", None)
    params: Any = None
    if is_dataclass(config) and not isinstance(config, type):
        params = _jsonable(asdict(config))
    return {
        "name": str(getattr(controller, "name", type(controller).__name__)),
        "class": f"{type(controller).__module__}.{type(controller).__qualname__}",
        "params": params,
    }


def _jsonable(value: Any) -> Any:
    """Enums to values, tuples to lists, non-finite floats to None (standard JSON)."""
    from enum import Enum

    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, Enum):
        return value.value
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, (np.floating, np.integer)):
        return _jsonable(value.item())
    return value
