"""Checks shared by the config loaders: every error names the file, the key path and the value.

The loaders of :mod:`envs2d.environment` and :mod:`envs2d.behaviour` take a plain mapping (what a
YAML file or the Hydra layer holds) and a ``source`` string naming where it came from, and reject
anything malformed before a simulation runs (S9).
"""

from __future__ import annotations

import difflib
import math
from collections.abc import Collection, Mapping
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
