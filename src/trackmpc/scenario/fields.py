"""Schema keys declared by the parameter dataclasses: each option is written once.

A key of a scenario block that sets a field of a parameter dataclass takes its range (the
field's :mod:`~trackmpc._validate` constraint as ``ge``/``gt``/``le``/``lt``), its description
(the field's entry in the dataclass's numpydoc ``Parameters``) and, unless the block only
overrides what is given, its default from that field (:func:`from_field`).  The dataclass
still checks the value when the block is built, so the schema and the object cannot disagree.
"""

from __future__ import annotations

import dataclasses
import inspect
import re
from typing import Any, cast

from pydantic import Field

from trackmpc._validate import Integer, Maybe, Real, constraint_of

__all__ = ["SOURCE_KEY", "field_doc", "from_field", "source_of"]

#: ``json_schema_extra`` key that records where a schema key is declared: ``"Owner.field"``.
SOURCE_KEY = "declared_by"

_ENTRY = re.compile(r"^(?P<names>[A-Za-z_][\w, ]*?)\s*:\s*(?P<type>.*)$")


def field_doc(owner: type, name: str) -> str:
    """The numpydoc ``Parameters`` entry of field ``name`` in ``owner`` or its bases, as one
    line ("" if none documents it)."""
    for cls in inspect.getmro(owner):
        doc = inspect.cleandoc(cls.__doc__ or "")
        lines = doc.splitlines()
        for i, line in enumerate(lines):
            match = _ENTRY.match(line)
            if not match or line.startswith(" "):
                continue
            names = [n.strip() for n in match.group("names").split(",")]
            if name not in names:
                continue
            body = []
            for text in lines[i + 1 :]:
                if text and not text.startswith(" "):
                    break
                body.append(text.strip())
            text = " ".join(" ".join(body).split())
            return _first_sentence(text)
    return ""


def _first_sentence(text: str) -> str:
    # a sentence ends at ". " before a capital letter (not inside "e.g. x" or "Eq. 5")
    match = re.search(r"(?<!\be\.g)(?<!\bEq)(?<!\bEqs)\.\s+(?=[A-Z])", text)
    return text[: match.start() + 1] if match else text


def _bounds(constraint: Any) -> dict[str, float]:
    if isinstance(constraint, Maybe):
        return _bounds(constraint.inner)
    if isinstance(constraint, Real):
        out: dict[str, float] = {}
        if constraint.low is not None:
            out["gt" if constraint.low_open else "ge"] = constraint.low
        if constraint.high is not None:
            out["lt" if constraint.high_open else "le"] = constraint.high
        return out
    if isinstance(constraint, Integer):
        bounds = {"ge": constraint.low, "le": constraint.high}
        return {k: v for k, v in bounds.items() if v is not None}
    return {}


def _field(owner: type, name: str) -> dataclasses.Field:
    for f in dataclasses.fields(owner):
        if f.name == name:
            return f
    raise AttributeError(f"{owner.__name__} has no field {name!r}")


def from_field(
    owner: type, name: str, *, override: bool = False, default: Any = dataclasses.MISSING
) -> Any:
    """The pydantic ``Field`` of a schema key that sets ``owner.name``.

    Parameters
    ----------
    owner : type
        The parameter dataclass (a :class:`~trackmpc._validate.Validated`).
    name : str
        Its field.
    override : bool
        The key overrides only when given: default None (the object's own value applies).
    default : optional
        The block's default where it differs from the dataclass's on purpose (rare; the test
        of the schema lists every such key).

    Returns
    -------
    pydantic.fields.FieldInfo
    """
    f = _field(owner, name)
    if override:
        value: Any = None
    elif default is not dataclasses.MISSING:
        value = default
    elif f.default is not dataclasses.MISSING:
        value = f.default
    else:
        raise TypeError(f"{owner.__name__}.{name} has no plain default: pass default=")
    doc = field_doc(owner, name)
    if override and doc:
        doc += " (null: the controller's own value)"
    return Field(
        value,
        description=doc or None,
        json_schema_extra={SOURCE_KEY: f"{owner.__name__}.{name}"},
        **cast(dict[str, Any], _bounds(constraint_of(f))),
    )


def source_of(info: Any) -> str | None:
    """``"Owner.field"`` for a schema key made by :func:`from_field`, else None."""
    extra = getattr(info, "json_schema_extra", None)
    return extra.get(SOURCE_KEY) if isinstance(extra, dict) else None
