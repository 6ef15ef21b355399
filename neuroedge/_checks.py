"""Field-naming validators used across the package: every error names the field it checks.

Also the declaration of scenario tables (:func:`spec`, :func:`param` and the field types
:data:`Integer`, :data:`Number`, :data:`Flag`, :data:`Numbers`): each field is declared once,
with its type, bounds and doc, and validated by pydantic."""

from __future__ import annotations

import dataclasses
import functools
import inspect
import math
import textwrap
from types import UnionType
from typing import Annotated, Literal, Union, get_args, get_origin

import numpy as np
from pydantic import BeforeValidator, ConfigDict, Field, ValidationError
from pydantic.dataclasses import dataclass as pydantic_dataclass
from pydantic_core import PydanticUndefined

from neuroedge.errors import NeuroedgeError, ScenarioError


def as_matrix(name: str, value, shape: tuple[int | None, int | None]) -> np.ndarray:
    """Convert ``value`` to a finite float matrix of ``shape`` (None = any) or raise.

    Parameters
    ----------
    name : str
        The field, for the error.
    value : array_like
        The matrix.
    shape : tuple of (int or None)
        Expected ``(rows, columns)``; None: any.

    Returns
    -------
    ndarray
    """
    try:
        arr = np.atleast_2d(np.asarray(value, dtype=float))
    except (TypeError, ValueError) as exc:
        raise NeuroedgeError(f"{name} must be a numeric matrix: {exc}") from None
    if arr.ndim != 2:
        raise NeuroedgeError(f"{name} must be 2-D, got {arr.ndim}-D")
    for axis, want in enumerate(shape):
        if want is not None and arr.shape[axis] != want:
            raise NeuroedgeError(f"{name} has shape {arr.shape}, expected {shape}")
    if not np.all(np.isfinite(arr)):
        raise NeuroedgeError(f"{name} contains NaN or inf")
    return arr


def as_vector(name: str, value, n: int | None = None) -> np.ndarray:
    """Convert ``value`` to a finite float vector of length ``n`` (None = any) or raise.

    Parameters
    ----------
    name : str
        The field, for the error.
    value : array_like
        The vector (flattened).
    n : int, optional
        Expected length; None: any.

    Returns
    -------
    ndarray
    """
    try:
        arr = np.asarray(value, dtype=float).reshape(-1)
    except (TypeError, ValueError) as exc:
        raise NeuroedgeError(f"{name} must be a numeric vector: {exc}") from None
    if n is not None and arr.size != n:
        raise NeuroedgeError(f"{name} has length {arr.size}, expected {n}")
    if not np.all(np.isfinite(arr)):
        raise NeuroedgeError(f"{name} contains NaN or inf")
    return arr


def as_positive(name: str, value) -> float:
    """A positive finite number, or a one-line error naming ``name``.

    Parameters
    ----------
    name : str
        The field, for the error.
    value : float
        The number.

    Returns
    -------
    float
    """
    try:
        value = float(value)
    except (TypeError, ValueError):
        raise NeuroedgeError(f"{name} must be a number, got {value!r}") from None
    if not (np.isfinite(value) and value > 0):
        raise NeuroedgeError(f"{name} must be a positive finite number, got {value}")
    return value


# --------------------------------------------------------------------------------------------
# Declared parameters: each field of a scenario table is declared once, with its type, bounds
# and doc, in a class decorated with :func:`spec`; pydantic validates it, every error names it.


def _integer(v):
    """An integer (a NumPy integer or a float with no fraction too); never a bool."""
    if isinstance(v, bool | np.bool_):
        raise ValueError("must be an integer, not a boolean")
    if isinstance(v, np.integer):
        return int(v)
    if isinstance(v, float | np.floating) and math.isfinite(v) and float(v).is_integer():
        return int(v)
    if not isinstance(v, int):
        raise ValueError("must be an integer")
    return v


def _number(v):
    """A finite real number (int, float or a NumPy scalar); never a bool or a string."""
    if isinstance(v, bool | np.bool_):
        raise ValueError("must be a number, not a boolean")
    if not isinstance(v, int | float | np.integer | np.floating):
        raise ValueError("must be a number")
    if not math.isfinite(float(v)):
        raise ValueError("must be a finite number")
    return float(v)


def _flag(v):
    """``true`` or ``false``, nothing else (no 0/1, no "yes")."""
    if not isinstance(v, bool | np.bool_):
        raise ValueError("must be true or false")
    return bool(v)


def _numbers(v):
    """A list of finite numbers (kept as a tuple)."""
    if isinstance(v, str | bytes | dict) or not hasattr(v, "__iter__"):
        raise ValueError("must be a list of numbers")
    return tuple(_number(x) for x in v)


#: An integer field (NumPy integers accepted; booleans and fractions rejected).
Integer = Annotated[int, BeforeValidator(_integer)]
#: A finite real number (booleans and strings rejected).
Number = Annotated[float, BeforeValidator(_number)]
#: ``true`` or ``false``.
Flag = Annotated[bool, BeforeValidator(_flag)]
#: A list of finite numbers, stored as a tuple.
Numbers = Annotated[tuple[float, ...], BeforeValidator(_numbers)]

_EXPLAIN = {
    "greater_than_equal": "must be >= {ge}",
    "greater_than": "must be > {gt}",
    "less_than_equal": "must be <= {le}",
    "less_than": "must be < {lt}",
    "literal_error": "must be one of {expected}",
    "missing_argument": "is required",
    "missing": "is required",
    "too_short": "must have at least {min_length} entries",
    "too_long": "must have at most {max_length} entries",
    "tuple_type": "must be a list",
    "list_type": "must be a list",
    "string_type": "must be a string",
}


def _where(section: str, loc: tuple) -> str:
    out = section
    for p in loc:
        out += f"[{p}]" if isinstance(p, int) else (f".{p}" if out else str(p))
    return out


def explain(section: str, exc: ValidationError) -> str:
    """One line naming the field of the first error of a pydantic ``ValidationError``.

    Parameters
    ----------
    section : str
        The table's name (``network``), prefixed to the field's.
    exc : pydantic.ValidationError

    Returns
    -------
    str
    """
    err = exc.errors(include_url=False)[0]
    where = _where(section, tuple(err.get("loc", ())))
    kind, ctx = err["type"], err.get("ctx") or {}
    if kind == "unexpected_keyword_argument":
        return f"unknown scenario key '{where}'"
    if kind == "value_error":
        cause = ctx.get("error")
        if isinstance(cause, NeuroedgeError):
            return str(cause)
        what = str(cause) if cause is not None else err["msg"]
    elif kind in _EXPLAIN:
        what = _EXPLAIN[kind].format(**ctx)
    else:
        what = err["msg"][:1].lower() + err["msg"][1:]
    if kind in ("missing_argument", "missing"):
        return f"{where} {what}"
    return f"{where} {what}, got {err.get('input')!r}"


_NAMES = {_integer: "int", _number: "float", _flag: "bool", _numbers: "list of float"}


def _type_name(annotation, metadata=()) -> str:
    """A short numpydoc type of a declared field."""
    for m in metadata:
        if isinstance(m, BeforeValidator) and m.func in _NAMES:
            return _NAMES[m.func]
    origin, args = get_origin(annotation), get_args(annotation)
    if origin is Annotated:
        return _type_name(args[0], annotation.__metadata__)
    if origin is Literal:
        return "{" + ", ".join(repr(a).replace("'", '"') for a in args) + "}"
    if origin in (UnionType, Union):
        names = [_type_name(a) for a in args if a is not type(None)]
        return " or ".join(names) + (" or None" if type(None) in args else "")
    if origin is tuple:
        return "list of " + _type_name(args[0])
    if origin is list:
        return "list of " + _type_name(args[0])
    return getattr(annotation, "__name__", str(annotation))


def _bounds(info) -> str:
    out = []
    for m in info.metadata:
        for attr, op in (("ge", ">="), ("gt", ">"), ("le", "<="), ("lt", "<")):
            if getattr(m, attr, None) is not None:
                out.append(f"{op} {getattr(m, attr)}")
    return ", ".join(out)


def declared(cls) -> list[dict]:
    """The declared fields of a :func:`spec` class, in order.

    Parameters
    ----------
    cls : type
        A class decorated with :func:`spec`.

    Returns
    -------
    list of dict
        ``name``, ``type`` (numpydoc), ``default``, ``bounds`` (e.g. ``">= 1"``), ``doc``.
    """
    rows = []
    for name, info in cls.__pydantic_fields__.items():
        default = info.default
        if default is PydanticUndefined:
            default = None if info.default_factory is None else info.default_factory()
        rows.append({"name": name, "type": _type_name(info.annotation, info.metadata),
                     "default": default, "required": info.is_required(), "bounds": _bounds(info),
                     "doc": info.description or ""})
    return rows


def _parameters_section(cls) -> str:
    lines = ["", "Parameters", "----------"]
    for row in declared(cls):
        extra = [row["bounds"]] if row["bounds"] else []
        if not row["required"]:
            extra.append(f"default {row['default']!r}")
        lines.append(f"{row['name']} : {row['type']}")
        doc = row["doc"] + (f" ({'; '.join(extra)})" if extra else "")
        lines.extend("    " + ln for ln in textwrap.wrap(doc, 88) or [""])
    return "\n".join(lines) + "\n"


def spec(section: str):
    """Declare a scenario table: a frozen pydantic dataclass whose fields carry their type,
    bounds and doc (``pydantic.Field(default, description=..., ge=...)``).

    The class is validated on construction (unknown keys rejected); any error becomes a
    one-line :class:`~neuroedge.errors.NeuroedgeError` naming ``section.field``. The class
    docstring gets a numpydoc ``Parameters`` section generated from the declarations, and the
    class gets ``field_names()``, ``to_dict()`` and ``section``.

    Parameters
    ----------
    section : str
        The scenario table the class describes (``"network"``).

    Returns
    -------
    callable
        The class decorator.
    """

    def decorate(cls):
        cls = pydantic_dataclass(frozen=True, config=ConfigDict(extra="forbid"))(cls)
        init = cls.__init__

        @functools.wraps(init)
        def __init__(self, *args, **kwargs):
            try:
                init(self, *args, **kwargs)
            except ValidationError as exc:
                raise ScenarioError(explain(section, exc)) from None

        cls.__init__ = __init__
        cls.section = section
        cls.field_names = classmethod(lambda c: set(c.__pydantic_fields__))
        if "to_dict" not in cls.__dict__:
            cls.to_dict = lambda self: dataclasses.asdict(self)
        doc = inspect.cleandoc(cls.__doc__ or "")
        if "\nParameters\n" not in doc:
            cls.__doc__ = doc + "\n" + _parameters_section(cls)
        return cls

    return decorate


def param(default=PydanticUndefined, doc: str = "", **bounds):
    """A declared field: its default, its doc and its bounds (``ge``, ``gt``, ``le``, ``lt``,
    ``min_length``, ``max_length``), in one place.

    Parameters
    ----------
    default : object, optional
        The default (omit: the field is required).
    doc : str
        What the field means (goes to the docstring and the schema).
    **bounds
        pydantic ``Field`` constraints.

    Returns
    -------
    pydantic.fields.FieldInfo
    """
    return Field(default, description=doc, **bounds)
