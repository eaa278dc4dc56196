"""The one way the bench checks a parameter and says what it expected.

Bounds are named for what they mean, so no call has to remember a default inclusivity:
``at_least`` / ``at_most`` admit the bound, ``above`` / ``below`` exclude it. Every refusal is a
:class:`~kernel.errors.ConfigError` ``(owner, key, "a number in [0, 0.5] s, got 0.9")``: the
owner (a file, or a class for a constructor's argument), the key and the range as an interval.

Constructors check their own arguments with the class name as ``owner``; factories check a
table's keys (:func:`check_keys`), call the constructor and re-raise its errors with the file as
the owner (:func:`with_source`). :mod:`kernel.tables` reads TOML tables through these checks.
"""

from __future__ import annotations

import math
from collections.abc import Collection, Mapping
from numbers import Real

from kernel.errors import ConfigError

__all__ = ["check_integer", "check_keys", "check_number", "interval", "with_source"]


def _bound(value: float) -> str:
    return f"{value:g}"


def interval(
    *,
    at_least: float | None = None,
    above: float | None = None,
    at_most: float | None = None,
    below: float | None = None,
    infinite: bool = False,
) -> str:
    """The admitted range as an interval, e.g. ``[0, 0.5]``, ``(0, inf)`` or ``(-inf, inf)``;
    ``infinite``: an unbounded side admits the infinity itself (``(0, inf]``)."""
    if at_least is not None and above is not None:
        raise ValueError("give at most one of at_least and above")
    if at_most is not None and below is not None:
        raise ValueError("give at most one of at_most and below")
    low = at_least if at_least is not None else above
    high = at_most if at_most is not None else below
    left = "[" if at_least is not None or (infinite and low is None) else "("
    right = "]" if at_most is not None or (infinite and high is None) else ")"
    return (
        f"{left}{'-inf' if low is None else _bound(low)}, "
        f"{'inf' if high is None else _bound(high)}{right}"
    )


def _within(
    x: float,
    at_least: float | None,
    above: float | None,
    at_most: float | None,
    below: float | None,
) -> bool:
    return (
        (at_least is None or x >= at_least)
        and (above is None or x > above)
        and (at_most is None or x <= at_most)
        and (below is None or x < below)
    )


def check_number(
    owner: str,
    key: str,
    value: object,
    unit: str = "",
    *,
    at_least: float | None = None,
    above: float | None = None,
    at_most: float | None = None,
    below: float | None = None,
    allow_inf: bool = False,
) -> float:
    """``value`` as a float if it is a real number (not a bool) within the bounds.

    NaN is always refused, +/-inf only with ``allow_inf`` (and then only where the bounds
    admit it).

    :raises ConfigError: ``(owner, key, "a number in <interval> <unit>, got <value>")``.
    """
    span = interval(
        at_least=at_least, above=above, at_most=at_most, below=below, infinite=allow_inf
    )
    if isinstance(value, bool) or not isinstance(value, Real):
        raise ConfigError(owner, key, f"a number in {span}{_unit(unit)}, got {value!r}")
    number = float(value)
    finite = math.isfinite(number) or (allow_inf and not math.isnan(number))
    if not (finite and _within(number, at_least, above, at_most, below)):
        raise ConfigError(owner, key, f"a number in {span}{_unit(unit)}, got {value!r}")
    return number


def check_integer(
    owner: str,
    key: str,
    value: object,
    unit: str = "",
    *,
    at_least: int | None = None,
    at_most: int | None = None,
    strict: bool = False,
) -> int:
    """``value`` as an int if it is an integral number within the bounds (2.0 is accepted
    unless ``strict``, 2.5 and True never are).

    :raises ConfigError: ``(owner, key, "an integer in <interval> <unit>, got <value>")``.
    """
    span = interval(at_least=at_least, at_most=at_most)
    what = f"an integer in {span}{_unit(unit)}, got {value!r}"
    if isinstance(value, bool) or not isinstance(value, int if strict else Real):
        raise ConfigError(owner, key, what)
    number = float(value)
    if not math.isfinite(number) or number != math.floor(number):
        raise ConfigError(owner, key, what)
    integer = int(value) if isinstance(value, int) else int(number)
    if not _within(integer, at_least, None, at_most, None):
        raise ConfigError(owner, key, what)
    return integer


def _unit(unit: str) -> str:
    return f" {unit}" if unit else ""


def check_keys(
    source: str,
    kind: str,
    params: Mapping[str, object],
    required: Collection[str],
    optional: Collection[str] = (),
) -> None:
    """Refuse unknown keys and missing required keys, naming the key and the allowed ones."""
    allowed = sorted({*required, *optional})
    listing = ", ".join(allowed) if allowed else "no keys"
    for key in sorted(params, key=str):
        if key not in allowed:
            raise ConfigError(
                source, str(key), f"not a parameter of {kind!r}; expected one of: {listing}"
            )
    for key in sorted(required):
        if key not in params:
            raise ConfigError(source, key, f"required for {kind!r} (missing); keys: {listing}")


def with_source(err: ConfigError, source: str) -> ConfigError:
    """The same error (key, expected) attributed to ``source``; raise it ``from err``."""
    return ConfigError(source, err.key, err.expected)
