"""Declarative parameter checks: one rule set, used by every parameter dataclass.

In the spirit of scikit-learn's parameter constraints, a field declares what it accepts and a
shared ``__post_init__`` enforces it, so every dataclass rejects a bad value the same way, with
the same message shape::

    InputLimits.max_speed_mps = -1 is not allowed: it must be a finite number > 0

Use::

    @dataclass(frozen=True, kw_only=True)
    class InputLimits(Validated):
        max_speed_mps: float = param(0.6, Real(0.0, low_open=True))   # Table 2

Constraints: :class:`Real` (a real number, never a bool, finite unless ``allow_inf``, optionally
bounded; stored as ``float``), :class:`Integer` (an ``int``, never a bool, optionally bounded),
:class:`Choice` (a member or value of an ``Enum``; stored as the member), :class:`Flag` (``True``
or ``False``), :class:`InstanceOf`, :class:`Maybe` (``None`` or what the inner constraint
accepts), :class:`Vector` (a sequence, of a fixed length if given, stored as a tuple) and
:class:`Text` (a non-empty string).  Each also knows values it must reject, one it accepts and a
one-line description for the generated documentation.  A class sets ``_error`` to raise a more
specific :class:`~trackmpc.errors.InvalidParameterError`; cross-field rules go in its own
``__post_init__`` after ``super().__post_init__()`` and raise through :func:`reject`.
"""

from __future__ import annotations

import dataclasses
import math
import numbers
from collections.abc import Mapping, Sequence
from enum import Enum
from typing import Any, ClassVar, NoReturn

from trackmpc.errors import InvalidParameterError

__all__ = [
    "Choice",
    "config_with",
    "Constraint",
    "Flag",
    "InstanceOf",
    "Integer",
    "Maybe",
    "Real",
    "Text",
    "Validated",
    "Vector",
    "FINITE",
    "FLAG",
    "NON_NEGATIVE",
    "POSITIVE",
    "POSITIVE_INT",
    "check",
    "constraint_of",
    "param",
    "reject",
]

_KEY = "trackmpc_constraint"


class _Rejected(Exception):
    """Raised by a constraint; carries nothing (the constraint's description is the message)."""


class Constraint:
    """What one field accepts.  Subclasses implement :meth:`coerce` and :meth:`describe`."""

    def coerce(self, value: Any) -> Any:
        """The value to store, or raise ``_Rejected``."""
        raise NotImplementedError

    def describe(self) -> str:
        """What is allowed, as the end of "it must be ..."."""
        raise NotImplementedError

    def invalid_examples(self) -> tuple[Any, ...]:
        """Values this constraint must reject (for the fuzz test)."""
        return (object(),)

    def valid_example(self) -> Any:
        """One value this constraint accepts."""
        raise NotImplementedError


def _is_real(value: Any) -> bool:
    return (
        isinstance(value, numbers.Real)
        and not isinstance(value, bool)
        and type(value).__name__ != "bool_"
    )


def _fmt(x: float) -> str:
    return f"{x:g}"


class Real(Constraint):
    """A real number in an interval; stored as ``float``.

    Parameters
    ----------
    low, high : float, optional
        Bounds (None: unbounded on that side).
    low_open, high_open : bool
        Exclude the bound itself.
    allow_inf : bool
        Accept +-inf where the bounds allow it (for "no limit").
    """

    def __init__(
        self,
        low: float | None = None,
        high: float | None = None,
        *,
        low_open: bool = False,
        high_open: bool = False,
        allow_inf: bool = False,
    ) -> None:
        self.low, self.high = low, high
        self.low_open, self.high_open = low_open, high_open
        self.allow_inf = allow_inf

    def coerce(self, value: Any) -> float:
        if not _is_real(value):
            raise _Rejected
        v = float(value)
        if math.isnan(v) or (math.isinf(v) and not self.allow_inf):
            raise _Rejected
        if self.low is not None and (v < self.low or (self.low_open and v == self.low)):
            raise _Rejected
        if self.high is not None and (v > self.high or (self.high_open and v == self.high)):
            raise _Rejected
        return v

    def describe(self) -> str:
        kind = "a number" if self.allow_inf else "a finite number"
        lo, hi = self.low, self.high
        if lo is not None and hi is not None:
            text = (
                f"{kind} in {'(' if self.low_open else '['}{_fmt(lo)}, {_fmt(hi)}"
                f"{')' if self.high_open else ']'}"
            )
        elif lo is not None:
            text = f"{kind} {'>' if self.low_open else '>='} {_fmt(lo)}"
        elif hi is not None:
            text = f"{kind} {'<' if self.high_open else '<='} {_fmt(hi)}"
        else:
            text = kind
        if self.allow_inf:
            text += " (inf allowed)"
        return text

    def invalid_examples(self) -> tuple[Any, ...]:
        out: list[Any] = [True, "1.0", None, math.nan]
        if not self.allow_inf:
            out += [math.inf, -math.inf]
        if self.low is not None:
            out.append(self.low if self.low_open else self.low - 1.0)
        if self.high is not None:
            out.append(self.high if self.high_open else self.high + 1.0)
        return tuple(out)

    def valid_example(self) -> float:
        lo, hi = self.low, self.high
        if lo is not None and hi is not None:
            return 0.5 * (lo + hi)
        if lo is not None:
            return lo + 1.0
        if hi is not None:
            return hi - 1.0
        return 1.0


class Integer(Constraint):
    """An ``int`` (never a bool) in ``[low, high]``."""

    def __init__(self, low: int | None = None, high: int | None = None) -> None:
        self.low, self.high = low, high

    def coerce(self, value: Any) -> int:
        if not isinstance(value, numbers.Integral) or isinstance(value, bool):
            raise _Rejected
        v = int(value)
        if (self.low is not None and v < self.low) or (self.high is not None and v > self.high):
            raise _Rejected
        return v

    def describe(self) -> str:
        if self.low is not None and self.high is not None:
            return f"an integer in [{self.low}, {self.high}]"
        if self.low is not None:
            return f"an integer >= {self.low}"
        if self.high is not None:
            return f"an integer <= {self.high}"
        return "an integer"

    def invalid_examples(self) -> tuple[Any, ...]:
        out: list[Any] = [True, 1.5, "1", None]
        if self.low is not None:
            out.append(self.low - 1)
        if self.high is not None:
            out.append(self.high + 1)
        return tuple(out)

    def valid_example(self) -> int:
        return self.low if self.low is not None else (self.high if self.high is not None else 1)


class Choice(Constraint):
    """A member of ``enum`` or one of its values; stored as the member."""

    def __init__(self, enum: type[Enum]) -> None:
        self.enum = enum

    def coerce(self, value: Any) -> Enum:
        try:
            return self.enum(value)
        except (ValueError, TypeError):
            raise _Rejected from None

    def describe(self) -> str:
        return "one of " + ", ".join(str(m.value) for m in self.enum)

    def invalid_examples(self) -> tuple[Any, ...]:
        return ("no-such-option", 3.5, None)

    def valid_example(self) -> Enum:
        return next(iter(self.enum))


class Flag(Constraint):
    """``True`` or ``False``."""

    def coerce(self, value: Any) -> bool:
        if not isinstance(value, bool):
            raise _Rejected
        return value

    def describe(self) -> str:
        return "true or false"

    def invalid_examples(self) -> tuple[Any, ...]:
        return (1, "yes", None)

    def valid_example(self) -> bool:
        return True


class InstanceOf(Constraint):
    """An instance of ``cls`` (a class or a tuple of classes)."""

    def __init__(self, cls: type | tuple[type, ...], example: Any = None) -> None:
        self.cls = cls
        self._example = example

    def coerce(self, value: Any) -> Any:
        if not isinstance(value, self.cls):
            raise _Rejected
        return value

    def describe(self) -> str:
        classes = self.cls if isinstance(self.cls, tuple) else (self.cls,)
        return "a " + " or ".join(c.__name__ for c in classes)

    def invalid_examples(self) -> tuple[Any, ...]:
        return (object(), "text", None)

    def valid_example(self) -> Any:
        if self._example is not None:
            return self._example() if callable(self._example) else self._example
        cls = self.cls[0] if isinstance(self.cls, tuple) else self.cls
        return cls()


class Maybe(Constraint):
    """``None`` or what ``inner`` accepts."""

    def __init__(self, inner: Constraint, meaning: str = "") -> None:
        self.inner = inner
        self.meaning = meaning

    def coerce(self, value: Any) -> Any:
        return None if value is None else self.inner.coerce(value)

    def describe(self) -> str:
        none = f"null ({self.meaning})" if self.meaning else "null"
        return f"{self.inner.describe()} or {none}"

    def invalid_examples(self) -> tuple[Any, ...]:
        return tuple(v for v in self.inner.invalid_examples() if v is not None)

    def valid_example(self) -> Any:
        return self.inner.valid_example()


class Vector(Constraint):
    """A sequence of ``length`` items (any length if None) that ``item`` accepts; a tuple."""

    def __init__(self, item: Constraint, length: int | None = None, *, min_length: int = 0) -> None:
        self.item, self.length, self.min_length = item, length, min_length

    def coerce(self, value: Any) -> tuple[Any, ...]:
        if (
            isinstance(value, (str, bytes))
            or not isinstance(value, Sequence)
            and not hasattr(value, "__array__")
        ):
            raise _Rejected
        items = tuple(value)
        if (self.length is not None and len(items) != self.length) or len(items) < self.min_length:
            raise _Rejected
        return tuple(self.item.coerce(v) for v in items)

    def describe(self) -> str:
        what = self.item.describe()
        if self.length is not None:
            return f"{self.length} items, each {what}"
        if self.min_length:
            return f"a list of at least {self.min_length} items, each {what}"
        return f"a list whose items are each {what}"

    def invalid_examples(self) -> tuple[Any, ...]:
        good = self.item.valid_example()
        bad_item = self.item.invalid_examples()[0]
        n = self.length if self.length is not None else max(self.min_length, 1)
        out: list[Any] = ["abc", None, (bad_item,) * n]
        if self.length is not None:
            out.append((good,) * (self.length + 1))
        return tuple(out)

    def valid_example(self) -> tuple[Any, ...]:
        n = self.length if self.length is not None else self.min_length
        return (self.item.valid_example(),) * n


class Text(Constraint):
    """A non-empty string."""

    def coerce(self, value: Any) -> str:
        if not isinstance(value, str) or not value:
            raise _Rejected
        return value

    def describe(self) -> str:
        return "a non-empty string"

    def invalid_examples(self) -> tuple[Any, ...]:
        return ("", 5, None)

    def valid_example(self) -> str:
        return "name"


#: Shared instances of the most common constraints (constraints are immutable).
POSITIVE = Real(0.0, low_open=True)
NON_NEGATIVE = Real(0.0)
FINITE = Real()
POSITIVE_INT = Integer(1)
FLAG = Flag()


def param(
    default: Any = dataclasses.MISSING,
    constraint: Constraint | None = None,
    *,
    factory: Any = dataclasses.MISSING,
) -> Any:
    """A dataclass field carrying its constraint (``factory`` for mutable or computed defaults)."""
    metadata = {_KEY: constraint} if constraint is not None else {}
    if factory is not dataclasses.MISSING:
        return dataclasses.field(default_factory=factory, metadata=metadata)
    return dataclasses.field(default=default, metadata=metadata)


def constraint_of(f: dataclasses.Field) -> Constraint | None:
    """The constraint a field declares, if any."""
    return f.metadata.get(_KEY)


def reject(
    owner: str,
    name: str,
    value: Any,
    allowed: str,
    error: type[InvalidParameterError] = InvalidParameterError,
) -> NoReturn:
    """Raise ``error`` with the project's message: ``owner.name = value is not allowed: ...``."""
    shown = repr(value)
    if len(shown) > 80:
        shown = shown[:77] + "..."
    raise error(f"{owner}.{name} = {shown} is not allowed: it must be {allowed}")


def check(
    owner: str,
    name: str,
    value: Any,
    constraint: Constraint,
    error: type[InvalidParameterError] = InvalidParameterError,
) -> Any:
    """Check one value (for function arguments); returns it coerced."""
    try:
        return constraint.coerce(value)
    except _Rejected:
        reject(owner, name, value, constraint.describe(), error)


class Validated:
    """Base of the parameter dataclasses: checks every field's declared constraint."""

    _error: ClassVar[type[InvalidParameterError]] = InvalidParameterError

    def __post_init__(self) -> None:
        owner = type(self).__name__
        for f in dataclasses.fields(self):  # type: ignore[arg-type]
            constraint = constraint_of(f)
            if constraint is None:
                continue
            value = getattr(self, f.name)
            coerced = check(owner, f.name, value, constraint, self._error)
            if coerced is not value:
                object.__setattr__(self, f.name, coerced)

    def _reject(self, name: str, allowed: str) -> NoReturn:
        """A cross-field rule failed for ``name``."""
        reject(type(self).__name__, name, getattr(self, name), allowed, self._error)


def config_with(
    base: Any, params: Mapping[str, Any], owner: str, allowed: list[str] | None = None
) -> Any:
    """``dataclasses.replace(base, **params)`` with an error naming an unknown key and the known
    ones (``allowed``, else every field of ``base``); ``owner`` names the controller."""
    names = {f.name for f in dataclasses.fields(base)}
    unknown = sorted(set(params) - names)
    if unknown:
        shown = allowed if allowed is not None else sorted(names)
        raise InvalidParameterError(
            f"controller {owner!r} does not take parameter(s) {unknown}: it takes "
            f"{', '.join(shown)}"
        )
    return dataclasses.replace(base, **params) if params else base
