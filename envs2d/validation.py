"""The one config validator: every error names the file, the key path and the value.

The loaders of :mod:`envs2d.environment` and :mod:`envs2d.behaviour` take a plain mapping (what a
YAML file or the Hydra layer holds) and a ``source`` string naming where it came from, and reject
anything malformed before a simulation runs (S9); they read each value with a :class:`Checker`.
Every other config block is a frozen parameter dataclass, read field by field from its type hints
by :func:`read_dataclass` (built on the same :class:`Checker`): ``pipeline.settings.config`` reads
a trial's blocks with it, :mod:`envs2d.files` the world's file for the render command.
"""

from __future__ import annotations

import dataclasses
import difflib
import functools
import math
import re
import types
import typing
from collections.abc import Callable, Collection, Mapping
from dataclasses import dataclass
from typing import Any


class ConfigError(ValueError):
    """A config value is missing, of the wrong type or out of range.

    Parameters
    ----------
    source : str
        Where the mapping came from (usually a file path).
    key : str
        Key path of the offending entry, e.g. ``terms[2].weight``.
    value : object
        The offending value (``None`` when the key is missing).
    reason : str
        What is wrong, in words.
    """

    def __init__(self, source: str, key: str, value: object, reason: str) -> None:
        self.source = source
        self.key = key
        self.value = value
        self.reason = reason
        super().__init__(f"{source}: {key}: {reason} (got {value!r})")

    def __reduce__(self) -> tuple[type[ConfigError], tuple[str, str, object, str]]:
        # Picklable with its four arguments, so an error raised in a worker process reaches
        # the sweep intact (the default would call __init__ with the message alone).
        return (type(self), (self.source, self.key, self.value, self.reason))


def closest(name: str, candidates: Collection[str]) -> str | None:
    """The candidate closest to ``name`` (:func:`difflib.get_close_matches`), or None."""
    found = difflib.get_close_matches(name, sorted(candidates), n=1, cutoff=0.6)
    return found[0] if found else None


def unknown_key_reason(name: str, allowed: Collection[str]) -> str:
    """``unknown key (did you mean 'weight'? allowed: kind, weight)`` for a typo of a key."""
    guess = closest(name, allowed)
    hint = f"did you mean {guess!r}? " if guess is not None else ""
    return f"unknown key ({hint}allowed: {', '.join(sorted(allowed))})"


class Checker:
    """Reads typed values out of a config mapping, raising ``error_type`` with context.

    Parameters
    ----------
    source : str
        Where the mapping came from, repeated in every error message.
    error_type : type[ConfigError]
        The error raised (a subclass of :class:`ConfigError`).
    """

    def __init__(self, source: str, error_type: type[ConfigError]) -> None:
        self.source = source
        self.error_type = error_type

    def fail(self, key: str, value: object, reason: str) -> ConfigError:
        """Return (for the caller to raise) an error about ``key``."""
        return self.error_type(self.source, key, value, reason)

    def mapping(self, value: object, key: str) -> Mapping[str, Any]:
        """Return ``value`` if it is a mapping with string keys."""
        if not isinstance(value, Mapping) or not all(isinstance(k, str) for k in value):
            raise self.fail(key, value, "expected a mapping with string keys")
        return value

    def keys(
        self,
        mapping: Mapping[str, Any],
        key: str,
        required: Collection[str],
        optional: Collection[str] = (),
    ) -> None:
        """Reject unknown keys, then missing required keys, of ``mapping``.

        Unknown keys are reported first: a misspelt required key (``weigth:``) is then named as
        the unknown key it is, with the closest allowed key suggested, instead of as a missing
        ``weight``.
        """
        prefix = f"{key}." if key else ""
        allowed = set(required) | set(optional)
        for name in mapping:
            if name not in allowed:
                raise self.fail(f"{prefix}{name}", mapping[name], unknown_key_reason(name, allowed))
        for name in required:
            if name not in mapping:
                raise self.fail(f"{prefix}{name}", None, "missing required key")

    def string(self, value: object, key: str) -> str:
        """Return ``value`` if it is a non-empty string."""
        if not isinstance(value, str) or not value:
            raise self.fail(key, value, "expected a non-empty string")
        return value

    def real(self, value: object, key: str) -> float:
        """Return ``value`` as a float if it is a finite int or float (not a bool)."""
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise self.fail(key, value, "expected a number")
        if not math.isfinite(value):
            raise self.fail(key, value, "expected a finite number")
        return float(value)

    def integer(self, value: object, key: str) -> int:
        """Return ``value`` if it is an int (not a bool)."""
        if isinstance(value, bool) or not isinstance(value, int):
            raise self.fail(key, value, "expected an integer")
        return value

    def sequence(self, value: object, key: str, length: int) -> list[Any]:
        """Return ``value`` as a list if it is a list or tuple of ``length`` items."""
        if not isinstance(value, list | tuple) or len(value) != length:
            raise self.fail(key, value, f"expected a list of {length} items")
        return list(value)

    def real_pair(self, value: object, key: str) -> tuple[float, float]:
        """Return a pair of finite floats."""
        a, b = self.sequence(value, key, 2)
        return self.real(a, f"{key}[0]"), self.real(b, f"{key}[1]")

    def integer_pair(self, value: object, key: str) -> tuple[int, int]:
        """Return a pair of ints."""
        a, b = self.sequence(value, key, 2)
        return self.integer(a, f"{key}[0]"), self.integer(b, f"{key}[1]")


@dataclass(frozen=True)
class Range:
    """The values a numeric setting may take: ``low <= value <= high`` (or ``<`` if open)."""

    low: float = -math.inf
    high: float = math.inf
    open_low: bool = False
    open_high: bool = False

    def admits(self, value: float) -> bool:
        """Whether ``value`` lies in the range."""
        above = value > self.low if self.open_low else value >= self.low
        below = value < self.high if self.open_high else value <= self.high
        return above and below

    def __str__(self) -> str:
        if math.isinf(self.low) and math.isinf(self.high):
            return "any finite number"
        if math.isinf(self.high):
            return f"{'>' if self.open_low else '>='} {self.low:g}"
        left, right = "(" if self.open_low else "[", ")" if self.open_high else "]"
        return f"in {left}{self.low:g}, {self.high:g}{right}"


POSITIVE = Range(0.0, open_low=True)
NON_NEGATIVE = Range(0.0)
AT_LEAST_ONE = Range(1.0)
AT_LEAST_TWO = Range(2.0)
UNIT_INTERVAL = Range(0.0, 1.0)
ANY_FINITE = Range()


def range_checker(
    ranges: Mapping[str, Range], error_type: type[ConfigError] = ConfigError
) -> Callable[[float, str, str], None]:
    """A range check by dotted key (``world.noise_sigma``; list items share their list's range).

    The returned ``check(value, source, key)`` raises ``error_type`` if ``value`` lies outside
    the range of ``key``; a key without a range passes.
    """

    def check(value: float, source: str, key: str) -> None:
        allowed = ranges.get(re.sub(r"\[\d+\]", "", key))
        if allowed is not None and not allowed.admits(value):
            raise error_type(source, key, value, f"must be {allowed}")

    return check


def _no_range(value: float, source: str, key: str) -> None:
    """The range check of a reader without ranges: every finite number passes."""


@dataclass(frozen=True)
class _Reader:
    """One read of a dataclass tree: the error raised and the range check of every number."""

    source: str
    error_type: type[ConfigError]
    check_range: Callable[[float, str, str], None]

    def fail(self, key: str, value: object, reason: str) -> ConfigError:
        return self.error_type(self.source, key, value, reason)

    def number(self, value: Any, annotation: Any, key: str) -> Any:
        """A float or an int (finite, never a bool), range-checked (:class:`Checker`)."""
        checker = Checker(self.source, self.error_type)
        number = checker.real(value, key) if annotation is float else checker.integer(value, key)
        self.check_range(number, self.source, key)
        return number

    def items(self, value: Any, args: tuple[Any, ...], key: str) -> tuple[Any, ...]:
        """A tuple field: ``tuple[X, ...]`` of any length, or ``tuple[X, Y]`` of fixed length."""
        if not isinstance(value, list | tuple):
            raise self.fail(key, value, "expected a list")
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(self.convert(v, args[0], f"{key}[{i}]") for i, v in enumerate(value))
        if len(value) != len(args):
            raise self.fail(key, value, f"expected a list of {len(args)} items")
        return tuple(
            self.convert(v, a, f"{key}[{i}]")
            for i, (v, a) in enumerate(zip(value, args, strict=True))
        )

    def free_mapping(self, value: Any, key: str) -> dict[str, Any]:
        """A ``dict`` field: a free-form block (IPOPT options) whose numbers are checked."""
        if not isinstance(value, Mapping):
            raise self.fail(key, value, "expected a mapping")
        for name, item in value.items():
            if isinstance(item, int | float) and not isinstance(item, bool):
                Checker(self.source, self.error_type).real(item, f"{key}.{name}")
                self.check_range(item, self.source, f"{key}.{name}")
        return dict(value)

    def convert(self, value: Any, annotation: Any, key: str) -> Any:
        """Check and convert one config value against a dataclass field annotation."""
        origin = typing.get_origin(annotation)
        args = typing.get_args(annotation)
        if origin in (typing.Union, types.UnionType):
            if value is None and type(None) in args:
                return None
            (inner,) = [a for a in args if a is not type(None)]
            return self.convert(value, inner, key)
        if dataclasses.is_dataclass(annotation):
            return self.dataclass(typing.cast(type, annotation), value, key)
        if annotation is float or annotation is int:
            return self.number(value, annotation, key)
        if annotation is bool:
            if not isinstance(value, bool):
                raise self.fail(key, value, "expected true or false")
            return value
        if annotation is str:
            if not isinstance(value, str):
                raise self.fail(key, value, "expected a string")
            return value
        if origin is tuple:
            return self.items(value, args, key)
        if origin is dict:
            return self.free_mapping(value, key)
        raise TypeError(f"unsupported field annotation {annotation!r} at {key}")

    def dataclass(self, cls: type, mapping: Any, key: str) -> Any:
        """Build ``cls`` from ``mapping`` (:func:`read_dataclass`)."""
        if not isinstance(mapping, Mapping):
            raise self.fail(key, mapping, "expected a mapping")
        hints, fields = _init_fields(cls)
        for name in mapping:
            if name not in fields:
                raise self.fail(f"{key}.{name}", mapping[name], unknown_key_reason(name, fields))
        kwargs: dict[str, Any] = {}
        for name, f in fields.items():
            if name in mapping:
                kwargs[name] = self.convert(mapping[name], hints[name], f"{key}.{name}")
            elif f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
                raise self.fail(f"{key}.{name}", None, "missing required key")
        try:
            return cls(**kwargs)
        except (ValueError, TypeError) as error:
            raise self.rejected(error, mapping, key) from error

    def rejected(self, error: Exception, mapping: Mapping[str, Any], key: str) -> ConfigError:
        """The error of a value the dataclass's own ``__post_init__`` rejected."""
        # Dataclass checks start their message with the field they reject ("omega_max must
        # be > 0"); name that key and its value rather than the whole block.
        message = str(error)
        field_name = message.split(" ", 1)[0]
        if field_name in mapping:
            # "omega_max must be > 0, got -1.0" -> "must be > 0": the key and the value are
            # named by the error itself.
            reason = re.sub(r",? got .*$", "", message[len(field_name) :].strip())
            return self.fail(f"{key}.{field_name}", mapping[field_name], reason or message)
        return self.fail(key, dict(mapping), message)


@functools.cache
def _init_fields(
    cls: type,
) -> tuple[Mapping[str, Any], Mapping[str, dataclasses.Field[Any]]]:
    """The resolved annotations of ``cls`` and its ``__init__`` fields by name, once per class:
    ``typing.get_type_hints`` evaluates every annotation string again on each call, half of
    building a trial's settings (some 14 dataclasses a trial, in the pre-flight and again in
    the worker)."""
    hints = types.MappingProxyType(typing.get_type_hints(cls))
    fields = types.MappingProxyType({f.name: f for f in dataclasses.fields(cls) if f.init})
    return hints, fields


def read_dataclass(
    cls: type[Any],
    mapping: Any,
    source: str,
    key: str,
    error_type: type[ConfigError] = ConfigError,
    check_range: Callable[[float, str, str], None] = _no_range,
) -> Any:
    """Build the frozen dataclass ``cls`` from a config mapping, field by field.

    Parameters
    ----------
    cls : type
        A dataclass type; its fields are the allowed keys, its defaults the values of keys left
        out. Fields may be ``float``, ``int``, ``bool``, ``str``, ``X | None``, tuples
        (``tuple[X, ...]`` or of fixed length), ``dict`` (a free-form block) or dataclasses.
    mapping : Mapping
        The config block.
    source : str
        The config file the block comes from, repeated in every error.
    key : str
        Key path of the block (e.g. ``world``), prefixed to every error's key.
    error_type : type of ConfigError
        The error raised.
    check_range : callable, optional
        ``check_range(value, source, key)`` of every number read (:func:`range_checker`); by
        default numbers need only be finite.

    Raises
    ------
    ConfigError
        Of ``error_type``: unknown key, missing required key, wrong type, or a value the
        dataclass rejects.
    """
    return _Reader(source, error_type, check_range).dataclass(cls, mapping, key)
