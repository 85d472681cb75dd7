"""Declarative schemas of the input files: one table of fields that both validates and documents.

A :class:`Schema` lists the :class:`Field` s of one TOML table: name, kind, range, default,
unit and a one-line doc. :func:`validate` checks a parsed table against it before anything
runs (types: a boolean is not a number, a list is not a string; finiteness; ranges; unknown
keys; names that become file names) and raises a ConfigError naming the dotted key, the value
and what is allowed (an UnknownNameError for a ``type`` chosen from a registry).

The schemas live beside their loaders: ``SCENARIO_SCHEMA`` in tdcac_arm.scenario,
``ROBOT_FILE_SCHEMA`` (and the friction, sensor and actuator tables) in
tdcac_arm.robot_loading, ``TRAJECTORY_SCHEMA`` in tdcac_arm.trajectory.
``python -m tdcac_arm.schema > docs/scenarios.md`` renders all of them (:func:`reference_markdown`).
"""

from __future__ import annotations

import contextlib
import contextvars
import dataclasses as dc
import math
import numbers
import re
import sys
from typing import Any, Iterator, cast

import numpy as np

from .errors import ConfigError, UnknownNameError

__all__ = ["Field", "Schema", "validate", "check_field", "walk", "describe_range", "num",
           "reference_markdown", "file_integers", "NUMBER", "INTEGER", "BOOLEAN", "STRING",
           "JOINTS", "NUMBERS",
           "STRINGS", "TABLE", "NAME_OR_TABLE", "TABLES", "IDENTIFIER", "MAX_JOINTS"]

# Field kinds (also the "type" column of docs/scenarios.md).
NUMBER = "number"
INTEGER = "integer"
BOOLEAN = "boolean"
STRING = "string"
JOINTS = "number or list (per joint)"
NUMBERS = "list of numbers"
STRINGS = "list of strings"
TABLE = "table"
NAME_OR_TABLE = "name or table"
TABLES = "table of tables"

# Keys that become file names (result_<key>.npz): a letter or _, then letters, digits, _ or -,
# 64 characters at most (no path separator, dot, NUL or space can slip into a file name).
IDENTIFIER = r"[A-Za-z_][A-Za-z0-9_-]{0,63}"
MAX_JOINTS = 1000  # longest per-joint list accepted (no supported arm comes close)
MAX_STRING = 4096  # longest string (a path) accepted


@dc.dataclass(frozen=True)
class Field:
    """One key of a table.

    Attributes:
        name: the key.
        kind: one of the kind constants of this module.
        doc: one line for the reference.
        unit: SI unit of the value ("" for none).
        default: value used when the key is absent (None: not set; see ``doc``).
        required: the key must be present.
        lo, hi: allowed range of a number (each value of a list); for an integer too.
        lo_open, hi_open: the bound itself is excluded.
        allow_inf: +inf is allowed (an unlimited drive).
        choices: allowed strings.
        pattern: regular expression a string (or a TABLES key) must match in full.
        size: exact length of a NUMBERS list.
        special: strings a numeric field also takes (``mbar = "auto"``).
        table: schema of a TABLE, NAME_OR_TABLE or of each entry of a TABLES field.
        allow_empty: a string may be "" (free text); otherwise it must not be empty.
    """

    name: str
    kind: str
    doc: str
    unit: str = ""
    default: Any = None
    required: bool = False
    lo: float | None = None
    hi: float | None = None
    lo_open: bool = False
    hi_open: bool = False
    allow_inf: bool = False
    choices: tuple[str, ...] = ()
    pattern: str | None = None
    size: int | None = None
    special: tuple[str, ...] = ()
    table: "Schema | None" = None
    allow_empty: bool = False


@dc.dataclass(frozen=True)
class Schema:
    """The fields of one table; ``tag`` selects extra fields from ``variants`` by its value.

    Attributes:
        title: what the table is ("scenario", "robot", "friction"), used in messages.
        fields: fields every table of this kind may have (the tag field among them).
        tag: key whose value picks a variant (``type``), or None.
        variants: tag value -> the extra fields of that variant.
        tag_from_key: an absent tag defaults to the table's own key (``[controllers.tdcac]``).
        tag_what: what the tag names, for messages ("controller type").
    """

    title: str
    fields: tuple[Field, ...]
    tag: str | None = None
    variants: dict[str, tuple[Field, ...]] = dc.field(default_factory=dict)
    tag_from_key: bool = False
    tag_what: str = ""


# ----------------------------------------------------------------------------- validation
def _what(value: Any) -> str:
    """How a wrong value is described in a message."""
    if isinstance(value, (bool, np.bool_)):
        return "a boolean"
    for typ, name in ((str, "a string"), (dict, "a table"), ((list, tuple), "a list"),
                      (numbers.Real, "a number")):
        if isinstance(value, typ):
            return name
    return "nothing" if value is None else f"a {type(value).__name__}"


def num(x: float) -> str:
    """``x`` in short form: 1e6, 1e-6, 0.001, 100000."""
    return re.sub(r"e([+-])0*(\d)", lambda m: "e" + m.group(1).replace("+", "") + m.group(2),
                  f"{x:g}")


def _bounds(f: Field) -> str:
    fmt = (lambda x: str(int(x))) if f.kind == INTEGER else num
    parts = []
    if f.lo is not None:
        parts.append(f"{'>' if f.lo_open else '>='} {fmt(f.lo)}")
    if f.hi is not None:
        parts.append(f"{'<' if f.hi_open else '<='} {fmt(f.hi)}")
    return " and ".join(parts)


def describe_range(f: Field) -> str:
    """The allowed values of ``f`` in words, for the reference ("finite, > 0 and <= 1")."""
    if f.choices:
        return "one of: " + ", ".join(f.choices)
    if f.pattern:
        return f"matches {f.pattern}"
    text = _bounds(f)
    if f.kind in (NUMBER, JOINTS, NUMBERS):
        text = f"{text} (inf allowed)" if f.allow_inf else ("finite, " + text if text else "finite")
    if f.special:
        text += ", or " + ", ".join(f'"{s}"' for s in f.special)
    return f"{f.size} values, {text}" if f.size else text


def _allowed(f: Field) -> str:
    """The allowed values of ``f`` as a phrase, for messages."""
    rng = _bounds(f)
    number = (f"{'a' if f.allow_inf else 'a finite'} number{' ' + rng if rng else ''}"
              + (" (inf allowed)" if f.allow_inf else ""))
    text = {BOOLEAN: "true or false", INTEGER: f"an integer{' ' + rng if rng else ''}",
            NUMBER: number, JOINTS: f"{number}, or a list of them (one per joint)",
            NUMBERS: f"a list of {str(f.size) + ' ' if f.size else ''}numbers, each {number}",
            STRING: "a string", STRINGS: "a list of strings"}.get(f.kind, f"a {f.kind}")
    if f.special:
        text += ", or " + ", ".join(f'"{s}"' for s in f.special)
    return text + (f", {f.unit}" if f.unit else "")


def _number(f: Field, v: Any, name: str) -> Any:
    if isinstance(v, (bool, np.bool_)) or not isinstance(v, numbers.Real):
        raise ConfigError(name, v, f"{_allowed(f)}; got {_what(v)}")
    try:
        x = float(v)
    except OverflowError:  # an integer beyond float range
        x = math.inf if cast(int, v) > 0 else -math.inf
    if math.isnan(x) or (math.isinf(x) and not (f.allow_inf and x > 0)):
        raise ConfigError(name, v, _allowed(f))
    if f.lo is not None and (x <= f.lo if f.lo_open else x < f.lo):
        raise ConfigError(name, v, _allowed(f))
    if f.hi is not None and not math.isinf(x) and (x >= f.hi if f.hi_open else x > f.hi):
        raise ConfigError(name, v, _allowed(f))
    return v


_FILE_INTEGERS: contextvars.ContextVar[bool] = contextvars.ContextVar("file_integers",
                                                                     default=False)


@contextlib.contextmanager
def file_integers() -> Iterator[None]:
    """Within the block, integer fields must be integers (as a TOML file gives them): an
    integral float such as 10.0, accepted from the Python API, is refused."""
    token = _FILE_INTEGERS.set(True)
    try:
        yield
    finally:
        _FILE_INTEGERS.reset(token)


def _integer(f: Field, v: Any, name: str) -> int:
    # from the Python API an integral float (10.0) is accepted as that integer; in a file
    # (file_integers) it must be written as an integer
    if isinstance(v, float) and v.is_integer() and _FILE_INTEGERS.get():
        raise ConfigError(name, v, f"{_allowed(f)} (write {int(v)}, not {v!r})")
    ok = isinstance(v, (int, np.integer)) or (isinstance(v, float) and v.is_integer())
    if isinstance(v, (bool, np.bool_)) or not ok:
        raise ConfigError(name, v, f"{_allowed(f)}; got {_what(v)}")
    _number(f, v, name)
    return int(v)


def _string(f: Field, v: Any, name: str) -> str:
    if not isinstance(v, str):
        raise ConfigError(name, v, f"{_allowed(f)}; got {_what(v)}")
    if "\x00" in v or len(v) > MAX_STRING:
        raise ConfigError(name, v, f"a string without NUL characters, at most {MAX_STRING} long")
    if not v and not f.allow_empty:
        raise ConfigError(name, v, "a non-empty string" + (f" ({f.doc})" if f.doc else ""))
    if f.choices and v not in f.choices:
        raise ConfigError(name, v, "one of: " + ", ".join(f.choices))
    if f.pattern and not re.fullmatch(f.pattern, v):
        raise ConfigError(name, v, f"must match {f.pattern}")
    return v


def _list(f: Field, v: Any, name: str, item: Any) -> list:
    if isinstance(v, np.ndarray) and v.ndim == 1:
        v = v.tolist()
    if not isinstance(v, (list, tuple)):
        raise ConfigError(name, v, f"{_allowed(f)}; got {_what(v)}")
    if f.size is not None and len(v) != f.size:
        raise ConfigError(name, v, f"{_allowed(f)}; got {len(v)} values")
    if len(v) > MAX_JOINTS:
        raise ConfigError(name, f"<{len(v)} values>", f"at most {MAX_JOINTS} values")
    return [item(f, x, f"{name}[{i}]") for i, x in enumerate(v)]


def check_field(f: Field, v: Any, name: str) -> Any:
    """Check one value of field ``f`` (``name`` is its dotted key); return it (integers as int,
    tables checked recursively; numbers are returned unchanged so results stay bit-identical)."""
    k = f.kind
    if k == NUMBER:
        return _number(f, v, name)
    if k == INTEGER:
        return _integer(f, v, name)
    if k == BOOLEAN:
        if not isinstance(v, (bool, np.bool_)):
            raise ConfigError(name, v, f"true or false; got {_what(v)}")
        return bool(v)
    if k == STRING:
        return _string(f, v, name)
    if k == JOINTS:
        if isinstance(v, str) and v in f.special:
            return v
        if isinstance(v, (list, tuple, np.ndarray)) and np.ndim(v) >= 1:
            if len(v) == 0:
                raise ConfigError(name, v, f"{_allowed(f)}; got an empty list")
            _list(f, v, name, _number)
            return v
        return _number(f, v, name)
    if k == NUMBERS:
        _list(f, v, name, _number)
        return v
    if k == STRINGS:
        return _list(f, v, name, lambda _f, x, n: _string(dc.replace(f, kind=STRING), x, n))
    if k == NAME_OR_TABLE and not isinstance(v, dict):
        if not isinstance(v, str):
            raise ConfigError(name, v, f"a name or a table ({f.doc}); got {_what(v)}")
        return _string(f, v, name)
    if k in (TABLE, NAME_OR_TABLE):
        assert f.table is not None
        return validate(f.table, v, name + ".")
    if k == TABLES:
        return _tables(f, v, name)
    raise AssertionError(f"unknown field kind {k!r}")  # pragma: no cover


def _tables(f: Field, v: Any, name: str) -> dict:
    if not isinstance(v, dict) or not v:
        raise ConfigError(name, v, f"a table of at least one table ({f.doc})")
    assert f.table is not None
    out = {}
    for key, entry in v.items():
        if not isinstance(key, str) or not re.fullmatch(f.pattern or IDENTIFIER, key):
            raise ConfigError(f"{name} key", key, f"keys become file names: they must match "
                              f"{f.pattern or IDENTIFIER} (a letter or _, then letters, digits, _ "
                              "or -, at most 64 characters)")
        if not isinstance(entry, dict):
            raise ConfigError(f"{name}.{key}", entry, f"a table; got {_what(entry)}")
        out[key] = validate(f.table, entry, f"{name}.{key}.", key=key)
    return out


def _variant_fields(schema: Schema, data: dict, where: str, key: str | None) -> tuple[Field, ...]:
    if schema.tag is None:
        return ()
    tag = data.get(schema.tag, key if schema.tag_from_key else None)
    if tag is None:
        raise ConfigError(where + schema.tag, None, "required: one of " + ", ".join(schema.variants))
    if not isinstance(tag, str):
        raise ConfigError(where + schema.tag, tag, f"a string, one of {', '.join(schema.variants)}; "
                          f"got {_what(tag)}")
    if tag not in schema.variants:
        raise UnknownNameError(f"{schema.tag_what or schema.tag} ({where}{schema.tag})", tag,
                               schema.variants)
    return schema.variants[tag]


def validate(schema: Schema, data: Any, where: str = "", *, key: str | None = None) -> dict:
    """Check a parsed table against ``schema`` before anything is built from it.

    ``where`` prefixes every key in messages (``"robot."``); ``key`` is the table's own key
    in a TABLES field. Returns a checked copy (see :func:`check_field`); absent keys stay
    absent (the loader applies the documented defaults). Raises ConfigError naming the
    dotted key for an unknown key, a missing required key, a wrong type or range, and
    UnknownNameError for an unknown ``type``.
    """
    if not isinstance(data, dict):
        raise ConfigError(where.rstrip(". ") or schema.title, data, f"a table; got {_what(data)}")
    fields = schema.fields + _variant_fields(schema, data, where, key)
    known = {f.name: f for f in fields}
    for k in data:
        if k not in known:
            raise ConfigError(f"{where}{k}", data[k],
                              f"unknown {schema.title} key; allowed: {', '.join(sorted(known))}")
    out = {}
    for f in fields:
        if f.name in data:
            out[f.name] = check_field(f, data[f.name], where + f.name)
        elif f.required:
            article = "an" if f.name[0] in "aeiou" else "a"
            raise ConfigError(where + f.name, None,
                              f"required: a {schema.title} needs {article} {f.name} ({f.doc})")
    return out


# -------------------------------------------------------------------------------- docs
def walk(schema: Schema, prefix: str = "") -> Iterator[tuple[str, Field, str]]:
    """Every field of ``schema`` and of its nested tables, depth first:
    ``(dotted key, field, variant)`` with variant ``"type = x"`` for variant fields."""
    for f, variant in [(f, "") for f in schema.fields] + [
            (f, f"{schema.tag} = {tag}") for tag, fs in schema.variants.items() for f in fs]:
        yield prefix + f.name, f, variant
        if f.table is not None:
            sub = prefix + f.name + (".<key>." if f.kind == TABLES else ".")
            for path, g, var in walk(f.table, sub):
                yield path, g, var or variant


def _toml(value: Any) -> str:
    if isinstance(value, bool):
        return str(value).lower()
    if isinstance(value, str):
        return f'"{value}"'
    if isinstance(value, float) and math.isinf(value):
        return "inf"
    return "-" if value is None else repr(value)


def _cell(text: str) -> str:
    return text.replace("|", "\\|")


def _markdown(schema: Schema, prefix: str = "") -> list[str]:
    """One row per key; a key that several variants share identically is one row."""
    merged: dict[tuple[str, ...], list[str]] = {}
    for path, f, variant in walk(schema, prefix):
        default = "required" if f.required else _toml(f.default)
        row = (f"`{path}`", f.kind, describe_range(f), default, f.unit, f.doc)
        merged.setdefault(tuple(_cell(c) for c in row), []).append(variant)
    rows = ["| key | type | allowed | default | unit | description |", "|---|---|---|---|---|---|"]
    for (key, kind, allowed, default, unit, doc), variants in merged.items():
        if any(variants):
            tag = variants[0].split(" = ")[0]
            doc = f"[{tag} = {', '.join(v.split(' = ')[1] for v in variants)}] {doc}"
        rows.append(f"| {key} | {kind} | {allowed} | {default} | {unit} | {doc} |")
    return rows


def reference_markdown() -> str:
    """docs/scenarios.md: every key of scenario, robot and trajectory files, from the schemas."""
    from .robot_loading import ROBOT_FILE_SCHEMA
    from .scenario import SAMPLE_LIMITS, SCENARIO_SCHEMA
    from .trajectory import TRAJECTORY_SCHEMA

    lines = [
        "# Input file reference: scenarios, robots, trajectories",
        "",
        "Generated from the schemas in `tdcac_arm` by `python -m tdcac_arm.schema > "
        "docs/scenarios.md`",
        "(`tests/test_schema.py` fails when this file is out of date). Every key is checked for its",
        "type (a boolean is not a number, a list is not a string), finiteness and range when the",
        "file is loaded, before anything runs; an unknown key is an error. \"number or list (per",
        "joint)\" is one number for every joint or a list of one per joint; \"cmd\" is the command",
        f"unit (N*m, N or V). Strings hold no NUL character and at most {MAX_STRING} characters.",
        "A UTF-8 byte order mark at the start of a file is accepted.",
        "",
        "## Scenario files (`scenarios/*.toml`, `tdcac-arm run FILE`)",
        "",
        "Checks across keys:",
        "",
        *(f"- {item}" for item in SAMPLE_LIMITS),
        "",
        *_markdown(SCENARIO_SCHEMA),
        "",
        "## Robot files (`robots/*.toml`)",
        "",
        "Exactly one of `urdf`, `mjcf` and `example_robot_data`. The `friction`, `sensor` and `actuator`",
        "tables are those of a scenario's `[robot]` table (which updates the robot file's values).",
        "",
        *_markdown(ROBOT_FILE_SCHEMA),
        "",
        "## Trajectory files (`trajectories/*.toml`, or a scenario's inline `[trajectory]`)",
        "",
        *_markdown(TRAJECTORY_SCHEMA),
        "",
    ]
    return "\n".join(lines)


if __name__ == "__main__":  # pragma: no cover
    sys.stdout.write(reference_markdown())
