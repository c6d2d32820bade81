"""JSON form of the record dataclasses, read and written from their field declarations.

Every record type in :mod:`records.schema` is a frozen dataclass; this module turns one into
plain JSON values and back, driven by the fields' type hints, so that the writer (``pipeline``)
and the reader (``analysis``, the sweeper's resume check, ``pipeline.campaign.status``) share one
definition of every field. The rules:

* a field without a default is *required*: always written (``null`` if None), an error if absent;
* a field with a default is *optional*: written only when it differs from its default, the
  default when absent (so a field added later with a default leaves older records readable);
* a key that is not a field is an error (a typo in a writer, or a record of a newer schema);
* ``float``: a JSON number, ``null`` standing for NaN (strict JSON has no NaN or infinity);
* ``numpy.ndarray``: nested lists of numbers of the shape in the field's metadata
  (:func:`shaped`); a named dimension (``"T"``) must have one length in the whole document;
* ``tuple[X, ...]``: a list; :func:`sized` metadata names its length's dimension (``"T"``);
* ``Mapping[str, Any]``: any JSON object, kept as decoded (the resolved config).

Errors are :class:`RecordError`, naming the file and the dotted key.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import types
import typing
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import numpy as np

Shape = tuple[int | str, ...]
"""Array shape of a field: fixed lengths, or names of dimensions shared across a document."""


class RecordError(ValueError):
    """A record, trajectory or manifest that cannot be read; names the file and the key.

    Attributes
    ----------
    path : Path
        The file.
    detail : str
        What is wrong, without the file name.
    """

    def __init__(self, path: Path, detail: str) -> None:
        super().__init__(f"{path}: {detail}")
        self.path = path
        self.detail = detail


def shaped(*shape: int | str) -> dict[str, Shape]:
    """Field metadata of a float64 array of ``shape`` (names are shared dimensions):
    ``position: np.ndarray = field(metadata=shaped("T", 2))``."""
    return {"shape": shape}


def sized(length: str) -> dict[str, str]:
    """Field metadata of a tuple whose length is the named dimension ``length`` (e.g. ``T``)."""
    return {"length": length}


Where = tuple[Any, ...]
"""A key path built lazily while decoding: ``(parent, name)`` pairs, joined only for an error."""

Convert = Callable[[Any, "_Decoder", Where], Any]


@dataclasses.dataclass(frozen=True)
class _Field:
    name: str
    convert: Convert
    default: Any
    required: bool


@functools.cache
def _fields(cls: type) -> tuple[_Field, ...]:
    hints = typing.get_type_hints(cls)
    out = []
    for f in dataclasses.fields(cls):
        if not f.init:
            continue
        default = f.default
        if default is dataclasses.MISSING and f.default_factory is not dataclasses.MISSING:
            default = f.default_factory()
        convert = _converter(hints[f.name], tuple(sorted(f.metadata.items())))
        out.append(_Field(f.name, convert, default, default is dataclasses.MISSING))
    return tuple(out)


def _kind(value: Any) -> str:
    return "null" if value is None else type(value).__name__


def _where_text(where: Where) -> str:
    parts: list[str] = []
    while where:
        where, name = where
        parts.append(f"[{name}]" if isinstance(name, int) else f".{name}")
    return "".join(reversed(parts)).lstrip(".")


class _Decoder:
    """One document being decoded: its file (for errors) and its named dimensions."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self.dims: dict[str, tuple[int, Where]] = {}

    def fail(self, where: Where, message: str) -> RecordError:
        key = _where_text(where)
        return RecordError(self.path, f"key '{key}' {message}" if key else message)

    def bind(self, name: str, size: int, where: Where) -> None:
        known, first = self.dims.setdefault(name, (size, where))
        if known != size:
            raise self.fail(
                where, f"has {name} = {size}, but {name} = {known} at '{_where_text(first)}'"
            )


def _dataclass_converter(cls: type) -> Convert:
    def convert(value: Any, decoder: _Decoder, where: Where) -> Any:
        if not isinstance(value, Mapping):
            raise decoder.fail(where, f"must be an object, got {_kind(value)}")
        fields = _fields(cls)
        kwargs = {}
        n_known = 0
        for f in fields:
            if f.name in value:
                kwargs[f.name] = f.convert(value[f.name], decoder, (where, f.name))
                n_known += 1
            elif f.required:
                raise decoder.fail((where, f.name), "is missing")
        if n_known != len(value):
            names = {f.name for f in fields}
            unknown = next(str(k) for k in value if k not in names)
            raise decoder.fail((where, unknown), f"is not a field of {cls.__name__}")
        return cls(**kwargs)

    return convert


@functools.cache
def _converter(annotation: Any, metadata: tuple[tuple[str, Any], ...]) -> Convert:
    """The function that checks and converts one JSON value against a field's type."""
    meta = dict(metadata)
    origin, args = typing.get_origin(annotation), typing.get_args(annotation)
    if origin in (typing.Union, types.UnionType):
        (inner,) = [a for a in args if a is not type(None)]
        return _optional_converter(_converter(inner, metadata))
    if annotation is Any:
        return lambda value, decoder, where: value
    if dataclasses.is_dataclass(annotation):
        return _dataclass_converter(typing.cast(type, annotation))
    if annotation is np.ndarray:
        return _array_converter(meta["shape"])
    if annotation is float:
        return _number
    if annotation in _TYPE_WORDS:
        return _scalar_converter(annotation)
    if origin is typing.Literal:
        return _literal_converter(args)
    if origin is tuple:
        return _sequence_converter(_converter(args[0], ()), meta.get("length"))
    if origin in (Mapping, dict):
        return _mapping_converter(_converter(args[1], ()))
    raise TypeError(f"unsupported record field type {annotation!r}")


def _optional_converter(convert_inner: Convert) -> Convert:
    def optional(value: Any, decoder: _Decoder, where: Where) -> Any:
        return None if value is None else convert_inner(value, decoder, where)

    return optional


def _number(value: Any, decoder: _Decoder, where: Where) -> float:
    if value is None:
        return math.nan
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise decoder.fail(where, f"must be a number, got {_kind(value)}")
    return float(value)


def _scalar_converter(annotation: type) -> Convert:
    words = _TYPE_WORDS[annotation]

    def scalar(value: Any, decoder: _Decoder, where: Where) -> Any:
        if isinstance(value, bool) != (annotation is bool) or not isinstance(value, annotation):
            raise decoder.fail(where, f"must be {words}, got {_kind(value)}")
        return value

    return scalar


def _literal_converter(args: tuple[Any, ...]) -> Convert:
    def literal(value: Any, decoder: _Decoder, where: Where) -> Any:
        if value not in args:
            raise decoder.fail(where, f"must be one of {args}, got {value!r}")
        return value

    return literal


def _sequence_converter(item: Convert, length: Any) -> Convert:
    def sequence(value: Any, decoder: _Decoder, where: Where) -> tuple[Any, ...]:
        if not isinstance(value, list):
            raise decoder.fail(where, f"must be a list, got {_kind(value)}")
        if length is not None:
            decoder.bind(length, len(value), where)
        return tuple(item(v, decoder, (where, i)) for i, v in enumerate(value))

    return sequence


def _mapping_converter(entry: Convert) -> Convert:
    def mapping(value: Any, decoder: _Decoder, where: Where) -> dict[str, Any]:
        if not isinstance(value, Mapping):
            raise decoder.fail(where, f"must be an object, got {_kind(value)}")
        return {str(k): entry(v, decoder, (where, str(k))) for k, v in value.items()}

    return mapping


def _array_converter(shape: Shape) -> Convert:
    text = "(" + ", ".join(str(d) for d in shape) + ("," if len(shape) == 1 else "") + ")"
    empty_tail = tuple(d if isinstance(d, int) else 0 for d in shape[1:])

    def array(value: Any, decoder: _Decoder, where: Where) -> np.ndarray:
        try:
            out = np.asarray(value, dtype=float)
        except (TypeError, ValueError):
            raise decoder.fail(where, f"must be a numeric array of shape {text}") from None
        if out.size == 0 and len(shape) > 1:  # [] for (0, 2)
            out = out.reshape((0, *empty_tail))
        if out.ndim != len(shape):
            raise decoder.fail(where, f"must have shape {text}, got {out.shape}")
        for size, dim in zip(out.shape, shape, strict=True):
            if isinstance(dim, str):
                decoder.bind(dim, size, where)
            elif size != dim:
                raise decoder.fail(where, f"must have shape {text}, got {out.shape}")
        return out

    return array


_TYPE_WORDS: dict[Any, str] = {bool: "true or false", int: "an integer", str: "a string"}


def decode(cls: type, data: Any, path: Path) -> Any:
    """Build the dataclass ``cls`` from decoded JSON ``data`` (module docstring).

    Parameters
    ----------
    cls : type
        A record dataclass.
    data : Any
        The decoded JSON document.
    path : Path
        The file it came from, named in every error.

    Returns
    -------
    Any
        An instance of ``cls``.

    Raises
    ------
    RecordError
        A missing required key, an unknown key, a value of the wrong type or shape.
    """
    return _dataclass_converter(cls)(data, _Decoder(path), ())


def _same(value: Any, default: Any) -> bool:
    if isinstance(value, float) and isinstance(default, float):
        return value == default or (math.isnan(value) and math.isnan(default))
    if isinstance(value, np.ndarray) or isinstance(default, np.ndarray):
        return False
    return bool(value == default) if type(value) is type(default) else False


def _encode_value(value: Any) -> Any:
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return encode(value, type(value))
    if isinstance(value, np.ndarray):
        return _finite(value.astype(float).tolist())
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, tuple | list):
        return [_encode_value(v) for v in value]
    if isinstance(value, Mapping):
        return {str(k): _encode_value(v) for k, v in value.items()}
    if isinstance(value, np.generic):
        return _encode_value(value.item())
    return value


def _finite(value: Any) -> Any:
    if isinstance(value, list):
        return [_finite(v) for v in value]
    return value if not isinstance(value, float) or math.isfinite(value) else None


def encode(obj: Any, cls: type | None = None) -> dict[str, Any]:
    """The JSON object of a record dataclass (module docstring): optional fields at their
    default are left out, NaN and infinities become ``null``.

    Parameters
    ----------
    obj : dataclass instance
        The value to encode.
    cls : type, optional
        Encode the fields of this class (a base class of ``obj``'s); default ``type(obj)``.

    Returns
    -------
    dict
        Plain JSON values.
    """
    out: dict[str, Any] = {}
    for f in _fields(cls or type(obj)):
        value = getattr(obj, f.name)
        if not f.required and _same(value, f.default):
            continue
        out[f.name] = _encode_value(value)
    return out
