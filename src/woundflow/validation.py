"""One validation layer for the numbers a user gives (options, API arguments, config values).

Every check raises :class:`~woundflow.errors.ParameterError` with one line that names the
option, the rule and the value; sizes that a user's number sets (output frames, rings,
array elements) are bounded so that a typo is an error, not a 358 GiB allocation.
"""

from __future__ import annotations

import math
import numbers
from typing import Any

from woundflow.errors import ParameterError

__all__ = ["MAX_OUTPUT_FRAMES", "MAX_ELEMENTS", "check_number", "check_integer", "check_size", "check_pair"]

#: Most output frames one simulation may record (t_end / dt_output + 1).
MAX_OUTPUT_FRAMES = 200_000

#: Most elements of one array sized by a user's number (about 1.6 GB of float64).
MAX_ELEMENTS = 200_000_000


def _interval(minimum: float | None, maximum: float | None, lo_open: bool, hi_open: bool) -> str:
    left = "(" if lo_open or minimum is None else "["
    right = ")" if hi_open or maximum is None else "]"
    lo = "-inf" if minimum is None else f"{minimum:g}"
    hi = "inf" if maximum is None else f"{maximum:g}"
    return f"{left}{lo}, {hi}{right}"


def check_number(
    value: Any,
    name: str,
    *,
    minimum: float | None = None,
    maximum: float | None = None,
    lo_open: bool = False,
    hi_open: bool = False,
    unit: str = "",
) -> float:
    """A finite real number within [minimum, maximum] (ends open where asked), as float.

    Args:
        value: What the user gave (a bool, a string or None is refused, not converted).
        name: The option's name, quoted in the message (e.g. ``"--dt-output"``, ``"t_end"``).
        minimum, maximum: Bounds (None: unbounded on that side).
        lo_open, hi_open: Exclude the bound itself.
        unit: Unit shown after the interval.

    Raises:
        ParameterError: ``"<name> must be a finite number in <interval> <unit>, got <value>"``.
    """
    rule = f"a finite number in {_interval(minimum, maximum, lo_open, hi_open)}{' ' + unit if unit else ''}"
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise ParameterError(f"{name} must be {rule}, got {value!r} ({type(value).__name__})")
    number = float(value)
    ok = math.isfinite(number)
    if ok and minimum is not None:
        ok = number > minimum if lo_open else number >= minimum
    if ok and maximum is not None:
        ok = number < maximum if hi_open else number <= maximum
    if not ok:
        raise ParameterError(f"{name} must be {rule}, got {value!r}")
    return number


def check_integer(value: Any, name: str, *, minimum: int | None = None, maximum: int | None = None) -> int:
    """A whole number within [minimum, maximum], as int (2.0 is accepted, 2.5 and True are not).

    Raises:
        ParameterError: naming ``name``, the interval and the value.
    """
    rule = f"an integer in {_interval(minimum, maximum, False, False)}"
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise ParameterError(f"{name} must be {rule}, got {value!r} ({type(value).__name__})")
    if not math.isfinite(float(value)) or not float(value).is_integer():
        raise ParameterError(f"{name} must be {rule}, got {value!r}")
    number = int(float(value))
    if (minimum is not None and number < minimum) or (maximum is not None and number > maximum):
        raise ParameterError(f"{name} must be {rule}, got {value!r}")
    return number


def check_size(count: float, what: str, limit: int, because: str) -> int:
    """Refuse an allocation of ``count`` items above ``limit``, naming the option that sizes it.

    Args:
        count: How many items the user's numbers ask for (may be inf or NaN).
        what: What is counted, e.g. ``"output frames"``.
        limit: The most allowed.
        because: Which numbers set it, e.g. ``"t_end / dt_output = 48 / 1e-09"``.

    Raises:
        ParameterError: ``"<because> asks for <count> <what>; the limit is <limit>"``.
    """
    if not (count <= limit):
        shown = f"{count:.3g}" if math.isfinite(count) else str(count)
        raise ParameterError(f"{because} asks for {shown} {what}; the limit is {limit:,}")
    return int(count)


def check_pair(text: str, name: str) -> tuple[float, float]:
    """Two finite numbers ``"X,Y"`` (e.g. a gap center in um).

    Raises:
        ParameterError: naming ``name`` when the text is not two finite numbers.
    """
    parts = str(text).split(",")
    try:
        values = tuple(float(p) for p in parts)
    except ValueError:
        values = ()
    if len(values) != 2 or not all(math.isfinite(v) for v in values):
        raise ParameterError(f"{name} must be two finite numbers X,Y, got {text!r}")
    return values[0], values[1]
