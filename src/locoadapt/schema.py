"""Strict reading of the project's JSON files: one :class:`Reader` per file.

Every file format (course layout, weights, checkpoint, run config) is validated field by
field with these helpers, so that every problem gives one
:class:`~locoadapt.errors.UserError` line naming the file, the field path (e.g.
``sections[2].end_m``) and what was expected::

    course layout runs/v.json: field 'sections[2].end_m': expected a number > 12.5
    (its start_m), got 3.0

The rules are JSON's, read strictly: ``true``/``false`` are not numbers (Python's
``bool`` is an ``int``, JSON's is not), numbers must be finite (``load_json`` already
refuses NaN and Infinity constants, and ``1e999`` reads as infinity), objects may hold
only the fields of their format (a misspelt key is an error, not a silently ignored
one), and lists have the lengths the format says.

Plain validators rather than a schema library: the messages are the project's own (file,
field path, expectation, the value found), the checks that span fields (ordered,
non-overlapping sections; unique names across walls and steps; shapes that depend on
``n_kernels``) sit next to the per-field ones, and no dependency is added.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any, NoReturn

from locoadapt.errors import UserError

_MISSING = object()


def describe(value: Any) -> str:
    """A short description of a JSON value for messages: ``true``, ``"abc"``, ``3.5``,
    ``a list of 2``, ``an object``, ``null``."""
    if value is None:
        return "null"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int | float):
        text = repr(value)
        return text if len(text) <= 40 else text[:37] + "..."
    if isinstance(value, str):
        text = repr(value)
        return text if len(text) <= 42 else text[:39] + "...'"
    if isinstance(value, list | tuple):
        return f"a list of {len(value)}"
    if isinstance(value, Mapping):
        return "an object"
    return type(value).__name__


def is_number(value: Any) -> bool:
    """A JSON number (int or float, not a bool)."""
    return isinstance(value, int | float) and not isinstance(value, bool)


def is_integer(value: Any) -> bool:
    """A JSON integer (not a bool, not a float such as 3.0)."""
    return isinstance(value, int) and not isinstance(value, bool)


def join(path: str, key: str | int) -> str:
    """Field path of ``key`` below ``path``: ``a.b``, ``a[3]``."""
    if isinstance(key, int):
        return f"{path}[{key}]"
    return f"{path}.{key}" if path else key


@dataclass(frozen=True)
class Reader:
    """Validates the fields of one file; ``source`` names it in every message (e.g.
    ``"course layout runs/v.json"``)."""

    source: str

    # --- failing -----------------------------------------------------------------------
    def fail(self, path: str, expected: str, value: Any = _MISSING) -> NoReturn:
        """Raise the one-line error of field ``path``."""
        got = "" if value is _MISSING else f", got {describe(value)}"
        self.error(path, f"expected {expected}{got}")

    def error(self, path: str, text: str) -> NoReturn:
        """Raise ``source: field 'path': text``."""
        where = f"field {path!r}" if path else "top level"
        raise UserError(f"{self.source}: {where}: {text}")

    # --- containers --------------------------------------------------------------------
    def obj(self, value: Any, path: str, required: Iterable[str] = (),
            optional: Iterable[str] = ()) -> dict[str, Any]:
        """``value`` as an object with all ``required`` keys and no keys beyond
        ``required`` and ``optional``."""
        required, optional = tuple(required), tuple(optional)
        if not isinstance(value, dict):
            self.fail(path, "an object", value)
        for key in required:
            if key not in value:
                self.error(join(path, key), "missing field")
        allowed = set(required) | set(optional)
        unknown = sorted(str(k) for k in value if k not in allowed)
        if unknown:
            self.error(join(path, unknown[0]), "unknown field (allowed: "
                       + ", ".join(sorted(allowed)) + ")")
        return value

    def list(self, value: Any, path: str, length: int | None = None, min_length: int = 0,
             max_length: int | None = None, what: str = "") -> list[Any]:
        """``value`` as a list of ``length`` items (or ``min_length`` .. ``max_length``)."""
        items = f" {what}" if what else " items"
        if length is not None:
            expected = f"a list of {length}{items}"
        elif max_length is not None:
            expected = f"a list of {min_length} to {max_length}{items}"
        elif min_length:
            expected = f"a list of at least {min_length}{items}"
        else:
            expected = f"a list of{items}"
        if not isinstance(value, list):
            self.fail(path, expected, value)
        n = len(value)
        if (length is not None and n != length) or n < min_length or (
                max_length is not None and n > max_length):
            self.fail(path, expected, value)
        return value

    # --- scalars -----------------------------------------------------------------------
    def number(self, value: Any, path: str, *, gt: float | None = None,
               ge: float | None = None, lt: float | None = None, le: float | None = None,
               what: str = "") -> float:
        """``value`` as a finite float within the given bounds."""
        expected = _range_text("a number", gt, ge, lt, le) + (f" ({what})" if what else "")
        if not is_number(value) or not _finite(value):
            self.fail(path, expected.replace("a number", "a finite number", 1), value)
        v = float(value)
        if ((gt is not None and not v > gt) or (ge is not None and not v >= ge)
                or (lt is not None and not v < lt) or (le is not None and not v <= le)):
            self.fail(path, expected, value)
        return v

    def integer(self, value: Any, path: str, *, ge: int | None = None,
                le: int | None = None) -> int:
        """``value`` as an int (not a bool, not 3.0) within the given bounds."""
        expected = _range_text("an integer", None, ge, None, le)
        if not is_integer(value):
            self.fail(path, expected, value)
        if (ge is not None and value < ge) or (le is not None and value > le):
            self.fail(path, expected, value)
        return int(value)

    def string(self, value: Any, path: str, *, max_length: int = 200,
               nonempty: bool = True) -> str:
        """``value`` as a string (non-empty unless ``nonempty`` is False)."""
        expected = ("a non-empty string" if nonempty else "a string") + \
            f" of at most {max_length} characters"
        if not isinstance(value, str) or (nonempty and not value) or len(value) > max_length:
            self.fail(path, expected, value)
        return value

    def constant(self, value: Any, path: str, expected: Any) -> Any:
        """``value`` equal to ``expected`` and of its JSON type (``true`` is not 1)."""
        if type(value) is not type(expected) or value != expected:
            text = f'"{expected}"' if isinstance(expected, str) else describe(expected)
            self.fail(path, text, value)
        return value

    def vector(self, value: Any, path: str, length: int, *, gt: float | None = None,
               ge: float | None = None, lt: float | None = None, le: float | None = None,
               what: str = "numbers") -> tuple[float, ...]:
        """``value`` as ``length`` finite numbers within the given bounds."""
        items = self.list(value, path, length=length, what=what)
        return tuple(self.number(v, join(path, i), gt=gt, ge=ge, lt=lt, le=le)
                     for i, v in enumerate(items))

    def unique(self, names: Sequence[tuple[str, str]], what: str) -> None:
        """``names``: (field path, name) pairs that must all differ."""
        seen: dict[str, str] = {}
        for path, name in names:
            if name in seen:
                self.fail(path, f"a {what} not used before (already used by {seen[name]})",
                          name)
            seen[name] = path


def _finite(value: int | float) -> bool:
    """A finite number that a float holds (``math.isfinite`` raises OverflowError for an
    integer beyond float range)."""
    try:
        return math.isfinite(value)
    except OverflowError:
        return False


def _range_text(kind: str, gt, ge, lt, le) -> str:
    parts = []
    if gt is not None:
        parts.append(f"> {gt:g}")
    if ge is not None:
        parts.append(f">= {ge:g}")
    if lt is not None:
        parts.append(f"< {lt:g}")
    if le is not None:
        parts.append(f"<= {le:g}")
    return kind + (" " + " and ".join(parts) if parts else "")
