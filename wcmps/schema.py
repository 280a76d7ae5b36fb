"""Declarative checking of TOML tables: every key typed, ranged and named in the error.

A table is described by a dict ``{key: Key(...)}``. :func:`check_table` returns a plain dict
with defaults filled in, or raises :class:`~wcmps.errors.SceneError` with one line naming the
dotted key and what would have been valid. Nothing here knows about physics: ``wcmps.scene``
holds the scene's schemas and ``wcmps.dem_options`` the ``[dem]`` table's, both checked here.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Callable

from .errors import SceneError

REQUIRED = object()  # sentinel: the key has no default


@dataclass(frozen=True)
class Rule:
    """A condition a number must meet beyond its range, e.g. ``Rule(is_prime, "a prime")``.

    holds(value) -> bool; what: the noun phrase of the message ("must be a prime in [range]");
    why: said after it in brackets, if given.
    """

    holds: Callable[[Any], bool]
    what: str
    why: str = ""


@dataclass(frozen=True)
class Key:
    """One key of a table.

    kind: "float", "int", "str", "bool", "vec2" (two floats), "interval" (two increasing floats),
    "str_list", or "float_or_word": a float or the string ``word`` ("auto" unless given).
    low/high: inclusive bounds for numbers (None = unbounded); low_open/high_open make them
    exclusive. choices: allowed strings (for "str" and each item of "str_list"). rule: a
    further condition on a "float" or "int" value, checked after its range.
    """

    kind: str
    default: Any = REQUIRED
    low: float | None = None
    high: float | None = None
    low_open: bool = False
    high_open: bool = False
    choices: tuple[str, ...] = ()
    doc: str = ""
    unit: str = ""
    word: str = "auto"
    rule: Rule | None = None

    def range_text(self) -> str:
        if self.kind == "str_list":
            return "a list of " + ", ".join(repr(c) for c in self.choices)
        if self.choices:
            return "one of " + ", ".join(repr(c) for c in self.choices)
        if self.kind == "str":
            return "a string"
        if self.kind == "bool":
            return "true or false"
        lo = "-inf" if self.low is None else f"{self.low:g}"
        hi = "inf" if self.high is None else f"{self.high:g}"
        left = "(" if self.low_open or self.low is None else "["
        right = ")" if self.high_open or self.high is None else "]"
        unit = f" {self.unit}" if self.unit else ""
        return f"{left}{lo}, {hi}{right}{unit}"


def _in_range(spec: Key, value: float) -> bool:
    if not math.isfinite(value):
        return False
    if spec.low is not None and (value < spec.low or (spec.low_open and value == spec.low)):
        return False
    if spec.high is not None and (value > spec.high or (spec.high_open and value == spec.high)):
        return False
    return True


def _number(name: str, spec: Key, value: Any, integer: bool = False) -> float:
    kind_text = "an integer" if integer else "a number"
    if (isinstance(value, bool) or not isinstance(value, (int, float))
            or (integer and not float(value).is_integer())):
        raise SceneError(f"{name} = {value!r} must be {kind_text} in {spec.range_text()}")
    if not _in_range(spec, float(value)):
        raise SceneError(f"{name} = {value!r} is out of range {spec.range_text()}")
    number = int(value) if integer else float(value)
    if spec.rule is not None and not spec.rule.holds(number):
        why = f" ({spec.rule.why})" if spec.rule.why else ""
        raise SceneError(f"{name} = {value!r} must be {spec.rule.what} in {spec.range_text()}{why}")
    return number


def _pair(name: str, spec: Key, value: Any) -> tuple[float, float]:
    if (not isinstance(value, list) or len(value) != 2
            or any(isinstance(v, bool) or not isinstance(v, (int, float)) for v in value)):
        raise SceneError(f"{name} = {value!r} must be a list of two numbers")
    a, b = float(value[0]), float(value[1])
    for v in (a, b):
        if not _in_range(spec, v):
            raise SceneError(f"{name} = {value!r} has a value out of range {spec.range_text()}")
    if spec.kind == "interval" and not a < b:
        raise SceneError(f"{name} = {value!r} must be an increasing pair [start, end]")
    return a, b


def check_value(name: str, spec: Key, value: Any) -> Any:
    """Type- and range-check one value; ``name`` is the dotted key used in the message."""
    if spec.kind == "float":
        return _number(name, spec, value)
    if spec.kind == "int":
        return _number(name, spec, value, integer=True)
    if spec.kind == "float_or_word":
        if value == spec.word:
            return spec.word
        if isinstance(value, str):
            raise SceneError(f"{name} = {value!r} must be \"{spec.word}\" or a number in {spec.range_text()}")
        return _number(name, spec, value)
    if spec.kind == "bool":
        if not isinstance(value, bool):
            raise SceneError(f"{name} = {value!r} must be true or false")
        return value
    if spec.kind == "str":
        if not isinstance(value, str) or (spec.choices and value not in spec.choices):
            valid = spec.range_text() if spec.choices else "a string"
            raise SceneError(f"{name} = {value!r} must be {valid}")
        return value
    if spec.kind == "str_list":
        if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
            raise SceneError(f"{name} = {value!r} must be {spec.range_text()}")
        for v in value:
            if spec.choices and v not in spec.choices:
                raise SceneError(f"{name} has {v!r}; it must be {spec.range_text()}")
        if len(set(value)) != len(value):
            raise SceneError(f"{name} = {value!r} lists an entry twice")
        return tuple(value)
    if spec.kind in ("vec2", "interval"):
        return _pair(name, spec, value)
    raise AssertionError(f"unknown schema kind {spec.kind!r}")  # a bug in a schema, not user input


def check_table(prefix: str, table: Any, schema: dict[str, Key]) -> dict[str, Any]:
    """Check a TOML table against ``schema``; return the values with defaults filled in."""
    if not isinstance(table, dict):
        raise SceneError(f"[{prefix}] must be a table of keys")
    unknown = sorted(set(table) - set(schema))
    if unknown:
        raise SceneError(
            f"{prefix}.{unknown[0]} is not a known key; valid keys of [{prefix}]: "
            + ", ".join(schema))
    values = {}
    for key, spec in schema.items():
        name = f"{prefix}.{key}"
        if key in table:
            values[key] = check_value(name, spec, table[key])
        elif spec.default is REQUIRED:
            raise SceneError(f"{name} is missing; it must be {spec.range_text()}"
                             + (f" ({spec.doc})" if spec.doc else ""))
        else:
            default = list(spec.default) if isinstance(spec.default, (list, tuple)) else spec.default
            values[key] = check_value(name, spec, default) if default is not None else None
    return values


def describe(schema: dict[str, Key]) -> list[str]:
    """Lines ``key: doc, range, default`` for documentation and ``--help`` texts."""
    lines = []
    for key, spec in schema.items():
        default = "required" if spec.default is REQUIRED else f"default {spec.default!r}"
        lines.append(f"{key}: {spec.doc} ({spec.range_text()}; {default})")
    return lines
