"""Argument checks with one message shape: ``<name>: expected <what was expected>, got <the value>``.

Each check returns the value it accepted, normalised (``check_int`` an ``int``, ``check_float`` a ``float``),
and raises ``error`` (ValueError unless the caller names another class: :class:`grasp_env.errors.UserError`
for what a user typed, a config's or a store's own error class) with that message; ``type_error``, when given,
is raised instead for a value of the wrong type (e.g. TypeError for a list where a string was expected).
Standard library only, so every package (and the config loader) can use it.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Collection
from typing import Any, TypeVar

T = TypeVar("T")


def message(name: str, expected: str, value: Any) -> str:
    """The one message shape: ``f"{name}: expected {expected}, got {value!r}"``.

    :param name: the argument, option or config key (``"workers"``, ``"--scenes"``, ``"replay.seed"``).
    :param expected: what it has to be (``"an int >= 1"``, ``"one of ['a', 'b']"``).
    :param value: what it was.
    :returns: the message.
    """
    return f"{name}: expected {expected}, got {value!r}"


def bounds_text(
    minimum: Any = None, maximum: Any = None, exclusive_minimum: bool = False, exclusive_maximum: bool = False
) -> str:
    """The range part of an expectation: ``" >= 1"``, ``" > 0"``, ``" <= 5"``, ``" in [0, 1]"``, ``" in (0, 1)"``
    (empty without bounds)."""
    if minimum is not None and maximum is not None:
        return f" in {'(' if exclusive_minimum else '['}{minimum}, {maximum}{')' if exclusive_maximum else ']'}"
    if minimum is not None:
        return f" {'>' if exclusive_minimum else '>='} {minimum}"
    if maximum is not None:
        return f" {'<' if exclusive_maximum else '<='} {maximum}"
    return ""


def is_int(value: Any) -> bool:
    """Whether ``value`` is an integer (``int`` or a numpy integer), not a bool."""
    return isinstance(value, numbers.Integral) and not isinstance(value, bool)


def is_real(value: Any) -> bool:
    """Whether ``value`` is a real number (``int``, ``float``, a numpy number), not a bool."""
    return isinstance(value, numbers.Real) and not isinstance(value, bool)


def check_int(
    name: str,
    value: Any,
    minimum: int | None = None,
    maximum: int | None = None,
    *,
    note: str | None = None,
    error: type[Exception] = ValueError,
    type_error: type[Exception] | None = None,
) -> int:
    """``value`` as an ``int``, checked to be an integer (not a bool) in ``[minimum, maximum]``.

    :param name: what the message calls the value.
    :param value: the value to check; numpy integers are taken.
    :param minimum: the smallest value allowed (None: no lower bound).
    :param maximum: the largest value allowed (None: no upper bound).
    :param note: what the value counts, appended to the expectation in parentheses (``"scenes"``).
    :param error: the exception class raised.
    :param type_error: the class raised instead for a value that is no integer (None: ``error``).
    :returns: ``int(value)``.
    :raises error: ``"<name>: expected an int >= <minimum>, got <value>"`` (or ``in [lo, hi]``, ``<= hi``).
    """
    expected = "an int" + bounds_text(minimum, maximum) + (f" ({note})" if note else "")
    if not is_int(value):
        raise (type_error or error)(message(name, expected, value))
    if (minimum is not None and value < minimum) or (maximum is not None and value > maximum):
        raise error(message(name, expected, value))
    return int(value)


def check_float(
    name: str,
    value: Any,
    minimum: float | None = None,
    maximum: float | None = None,
    *,
    exclusive_minimum: bool = False,
    exclusive_maximum: bool = False,
    note: str | None = None,
    error: type[Exception] = ValueError,
    type_error: type[Exception] | None = None,
) -> float:
    """``value`` as a ``float``, checked to be a finite real number (not a bool) within the bounds.

    :param name: what the message calls the value.
    :param value: the value to check; ints and numpy numbers are taken.
    :param minimum: the lower bound (None: none); ``exclusive_minimum`` excludes it.
    :param maximum: the upper bound (None: none); ``exclusive_maximum`` excludes it.
    :param exclusive_minimum: whether the value must be above ``minimum`` rather than at least it.
    :param exclusive_maximum: whether the value must be below ``maximum`` rather than at most it.
    :param note: the unit or meaning, appended to the expectation in parentheses (``"m"``, ``"pixels"``).
    :param error: the exception class raised.
    :param type_error: the class raised instead for a value that is no real number (None: ``error``).
    :returns: ``float(value)``.
    :raises error: ``"<name>: expected a finite number > 0 (m), got <value>"`` and the like.
    """
    expected = (
        "a finite number"
        + bounds_text(minimum, maximum, exclusive_minimum, exclusive_maximum)
        + (f" ({note})" if note else "")
    )
    if not is_real(value):
        raise (type_error or error)(message(name, expected, value))
    number = float(value)
    below = minimum is not None and (number <= minimum if exclusive_minimum else number < minimum)
    above = maximum is not None and (number >= maximum if exclusive_maximum else number > maximum)
    if not math.isfinite(number) or below or above:
        raise error(message(name, expected, value))
    return number


def check_positive(name: str, value: Any, *, note: str | None = None, error: type[Exception] = ValueError) -> float:
    """``value`` as a finite ``float`` > 0 (:func:`check_float` with an exclusive minimum of 0).

    :returns: ``float(value)``.
    :raises error: ``"<name>: expected a finite number > 0, got <value>"``.
    """
    return check_float(name, value, 0, exclusive_minimum=True, note=note, error=error)


def check_choice(
    name: str,
    value: T,
    choices: Collection[Any],
    *,
    optional: bool = False,
    error: type[Exception] = ValueError,
    type_error: type[Exception] | None = None,
) -> T:
    """``value``, checked to be one of ``choices`` (or None, when ``optional``).

    :param name: what the message calls the value.
    :param value: the value to check.
    :param choices: the values allowed, in the order the message lists them.
    :param optional: whether None is allowed too (the message says ``None or one of ...``).
    :param error: the exception class raised.
    :param type_error: the class raised instead when the choices are strings and ``value`` is not one (its
        message adds ``(a string)``); None: ``error``.
    :returns: ``value``.
    :raises error: ``"<name>: expected one of [...], got <value>"``.
    """
    if optional and value is None:
        return value
    expected = ("None or " if optional else "") + f"one of {list(choices)}"
    if type_error is not None and not isinstance(value, str) and all(isinstance(c, str) for c in choices):
        raise type_error(message(name, expected + " (a string)", value))
    try:
        allowed = value in choices
    except TypeError:  # an unhashable value and a set of choices
        allowed = False
    if not allowed:
        raise error(message(name, expected, value))
    return value
