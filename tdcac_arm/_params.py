"""Validation helpers for per-joint parameter arrays (scalars broadcast to n joints)."""

from __future__ import annotations

import math
import numbers
from typing import Any

import numpy as np

from .errors import ConfigError, ShapeError


def per_joint(field: str, value: Any, n: int, *, min_value: float | None = None,
              strict: bool = False, allow_inf: bool = False) -> np.ndarray:
    """Return ``value`` as a float array of length ``n``; a scalar broadcasts.

    Raises ShapeError for a wrong length and ConfigError for a non-number (a boolean or a
    string is not a number), NaN, inf (unless ``allow_inf``) or a value below ``min_value``
    (``<=`` when ``strict``).
    """
    if not all_real(value):  # np.asarray would turn True into 1.0 and "5" into 5.0
        raise ConfigError(field, value, "expected a number or a list of numbers")
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError, OverflowError):
        raise ConfigError(field, value, "expected a number or a list of numbers") from None
    if arr.ndim == 0:
        arr = np.full(n, float(arr))
    elif arr.shape != (n,):
        raise ShapeError(field, value, f"expected a scalar or {n} values (one per joint)")
    else:
        arr = arr.copy()
    if np.isnan(arr).any() or (not allow_inf and np.isinf(arr).any()):
        raise ConfigError(field, value, "values must be finite numbers")
    if min_value is not None:
        bad = arr <= min_value if strict else arr < min_value
        if bad.any():
            op = ">" if strict else ">="
            raise ConfigError(field, value, f"every value must be {op} {min_value}")
    arr.setflags(write=False)
    return arr


def all_real(value: Any) -> bool:
    """True for a real number (not a boolean) or a (nested) list or array of them."""
    if isinstance(value, np.ndarray):
        return value.dtype.kind in "iuf"
    if isinstance(value, (list, tuple)):
        return all(all_real(v) for v in value)
    return isinstance(value, numbers.Real) and not isinstance(value, (bool, np.bool_))


def positive_float(field: str, value: Any, *, strict: bool = True) -> float:
    """A finite scalar > 0 (or >= 0 when not strict); a boolean or a string is not a number."""
    if not all_real(value) or isinstance(value, (list, tuple)):
        raise ConfigError(field, value, "expected a number")
    try:
        x = float(value)
    except (TypeError, ValueError, OverflowError):
        raise ConfigError(field, value, "expected a number") from None
    if not math.isfinite(x) or (x <= 0 if strict else x < 0):
        raise ConfigError(field, value, "must be a finite number " + ("> 0" if strict else ">= 0"))
    return x


def positive_int(field: str, value: Any, *, min_value: int = 1,
                 max_value: int | None = None) -> int:
    """An integer >= min_value (and <= max_value if given); bools rejected, an integral
    float accepted."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        if isinstance(value, float) and value.is_integer():
            value = int(value)
        else:
            raise ConfigError(field, value, f"expected an integer >= {min_value}")
    if value < min_value or (max_value is not None and value > max_value):
        raise ConfigError(field, value, f"must be an integer >= {min_value}"
                          + (f" and <= {max_value}" if max_value is not None else ""))
    return int(value)


def call_with_keywords(field: str, fn: Any, n: int, kwargs: dict) -> Any:
    """``fn(n, **kwargs)``; a TypeError from unknown or missing keywords becomes a
    ConfigError naming them and listing the keywords ``fn`` takes."""
    import inspect

    try:
        return fn(n, **kwargs)
    except TypeError as exc:
        from .errors import close_matches, did_you_mean

        allowed = [p for p in inspect.signature(fn).parameters if p not in ("self", "cls", "n")]
        unknown = sorted(set(kwargs) - set(allowed))
        if unknown:
            raise ConfigError(f"{field}.{unknown[0]}", kwargs[unknown[0]],
                              f"not a key of {field}; allowed: {', '.join(allowed)}"
                              + did_you_mean(close_matches(unknown[0], allowed))) from None
        raise ConfigError(field, sorted(kwargs),
                          f"missing keys ({exc}); allowed: {', '.join(allowed)}") from None
