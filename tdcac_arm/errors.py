"""One exception hierarchy for tdcac_arm.

Every message names the offending field, the value it had and what is allowed, so a
user can fix the input without reading the source.
"""

from __future__ import annotations

import difflib
import reprlib
from typing import Any, Iterable, Mapping

__all__ = [
    "TdcacError",
    "ConfigError",
    "UnknownNameError",
    "ShapeError",
    "DivergenceError",
    "FormatError",
    "IdentificationError",
    "close_matches",
    "did_you_mean",
    "short_repr",
]


class TdcacError(Exception):
    """Base class of every error tdcac_arm raises on purpose."""


class ConfigError(TdcacError, ValueError):
    """A parameter has a value outside its allowed range or type."""

    def __init__(self, field: str, value: Any, allowed: str) -> None:
        self.field, self.value, self.allowed = field, value, allowed
        super().__init__(f"{shorten(str(field))} = {short_repr(value)} is invalid: {allowed}")


class UnknownNameError(TdcacError, KeyError):
    """A name (robot, joint, controller, trajectory, scenario) is not known.

    The message suggests the closest valid names (did you mean ...?) and lists the valid
    names only when there are at most :data:`MAX_LISTED`; a longer list is named by its
    size and, for kinds the command line lists, the command that prints it. ``groups``
    (optional, ``{group: names}``, e.g. bundled and example-robot-data robots): list each
    short group and count each long one instead."""

    def __init__(self, kind: str, name: str, valid: Iterable[str],
                 groups: Mapping[str, Iterable[str]] | None = None) -> None:
        names = sorted(set(map(str, valid)))
        listed: dict[str, list[str]] = ({str(g): sorted(set(map(str, v))) for g, v in groups.items()}
                                        if groups else {"": names})
        self.kind, self.name = kind, name
        self.valid = sorted(set(names).union(*listed.values()))
        self.suggestions = close_matches(str(name)[:MAX_REPR], self.valid)
        valid_text = _valid_text(kind, listed)
        hint = (f"{did_you_mean(self.suggestions)} ({valid_text})" if self.suggestions
                else f"; {valid_text}")
        super().__init__(f"unknown {shorten(str(kind))} {short_repr(name)}{hint}")

    def __str__(self) -> str:  # KeyError would quote the whole message
        return str(self.args[0])


MAX_REPR = 200  # a value is echoed in a message up to this many characters
_REPR = reprlib.Repr()
_REPR.maxstring = _REPR.maxother = MAX_REPR
_REPR.maxlevel = 3


def shorten(text: str, limit: int = MAX_REPR) -> str:
    """``text`` cut to ``limit`` characters, ending in "..." (and the full length) when cut."""
    return text if len(text) <= limit else f"{text[:limit]}... ({len(text)} characters)"


def short_repr(value: Any) -> str:
    """repr(value) for a message: at most about MAX_REPR characters; a deeply nested value
    (whose repr would overflow the stack) is abbreviated by reprlib."""
    if isinstance(value, str) and len(value) > MAX_REPR:
        return shorten(repr(value[:MAX_REPR]), MAX_REPR + 2) + f" ({len(value)} characters)"
    try:
        text = repr(value)
    except RecursionError:
        text = _REPR.repr(value)
    return shorten(text)


MAX_LISTED = 12  # an unknown name's message lists the valid names up to this many
_LISTED_BY = {"robot": "robots", "scenario": "scenarios", "trajectory": "trajectories",
              "controller": "controllers"}  # kinds `tdcac-arm list WHAT` prints


def close_matches(name: Any, valid: Iterable[str], n: int = 3) -> list[str]:
    """Up to ``n`` valid names closest to ``name`` (difflib, best first; case is ignored,
    so "UR5" finds "ur5")."""
    names = list(dict.fromkeys(valid))
    by_lower: dict[str, str] = {}
    for v in names:
        by_lower.setdefault(v.lower(), v)
    found = difflib.get_close_matches(str(name).lower(), list(by_lower), n=n, cutoff=0.6)
    return [by_lower[f] for f in found]


def did_you_mean(suggestions: list[str]) -> str:
    """``"; did you mean 'a' or 'b'?"``, or "" without a suggestion."""
    return f"; did you mean {' or '.join(map(repr, suggestions))}?" if suggestions else ""


def _valid_text(kind: str, groups: dict[str, list[str]]) -> str:
    """Each group listed when short, counted when long (then where to list it)."""
    parts, long = [], False
    for group, names in groups.items():
        if len(names) <= MAX_LISTED:
            parts.append(f"{group or 'valid'}: {', '.join(names) or '(none)'}")
        else:
            parts.append(f"{len(names)} {group or 'valid'} names")
            long = True
    listed = _LISTED_BY.get(kind) if long else None
    return "; ".join(parts) + (f": tdcac-arm list {listed}" if listed else "")


class ShapeError(ConfigError):
    """An array has the wrong length (one value per joint, or a scalar, is expected)."""


class FormatError(TdcacError, ValueError):
    """A file could not be read: malformed, wrong format or from a newer version."""


class IdentificationError(TdcacError, ValueError):
    """The data cannot determine a parameter: ``parameter`` names it, ``reason`` says why."""

    def __init__(self, parameter: str, reason: str) -> None:
        self.parameter, self.reason = parameter, reason
        super().__init__(f"cannot identify {parameter}: {reason}")


class DivergenceError(TdcacError, ArithmeticError):
    """The closed loop left its bounds: non-finite state or error beyond the limit."""

    def __init__(self, t: float, joint: str, reason: str, last_good_q: Any = None) -> None:
        self.t, self.joint, self.reason, self.last_good_q = t, joint, reason, last_good_q
        super().__init__(f"diverged at t = {t:.6g} s on joint {joint!r}: {reason}")
