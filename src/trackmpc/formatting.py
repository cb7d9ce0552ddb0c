"""One number formatter for the tables and reports trackmpc writes (Markdown, console).

A table cell holds either a finite number, written with a fixed precision, or a placeholder for
"no value" (NaN, an infinity, ``None``, anything that is not a real number).  Which precision and
which placeholder depend on the table, so they are arguments; the rule itself is written once here.

============================  ==========================================  ===================
caller                        call                                        gives
============================  ==========================================  ===================
console tables (default)      ``format_number(1.234)``                    ``"1.23"``
fault-study table             ``format_number(x, 1, missing="-")``        ``"-"`` for NaN
campaign report               ``format_number(x, 3, significant=True,     ``"0.00123"``,
                              missing="–")``                              ``"12.3"``, ``"1235"``
============================  ==========================================  ===================
"""

from __future__ import annotations

import math
import numbers

__all__ = ["format_number"]


def format_number(
    value: object, digits: int = 2, *, significant: bool = False, missing: str = "n/a"
) -> str:
    """``value`` as table text: a finite real number with ``digits`` digits, else ``missing``.

    Parameters
    ----------
    value : object
        A real number (``int``, ``float``, numpy scalars).  ``None``, NaN, +-inf, booleans and
        anything that is not a real number are "no value".
    digits : int
        Fixed-point: digits after the decimal point (``f"{value:.{digits}f}"``).
        With ``significant``: significant digits (``f"{value:.{digits}g}"``), except that a
        number of magnitude ``>= 10**digits`` is written as a whole number (``"1235"``, never
        ``"1.23e+03"``).
    significant : bool
        Count significant digits instead of decimals (for columns whose values span orders of
        magnitude, such as p-values next to centimetres).
    missing : str
        Text for "no value" (``"n/a"``; the reports use a dash).

    Returns
    -------
    str
    """
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        return missing
    number = float(value)
    if not math.isfinite(number):
        return missing
    if not significant:
        return f"{number:.{digits}f}"
    return f"{number:.0f}" if abs(number) >= 10**digits else f"{number:.{digits}g}"
