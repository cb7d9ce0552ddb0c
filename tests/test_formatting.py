"""The table number formatter (trackmpc.formatting.format_number)."""

from __future__ import annotations

import math
from fractions import Fraction

import numpy as np
import pytest

from trackmpc.formatting import format_number


@pytest.mark.parametrize(
    "value,digits,text",
    [
        (1.234, 2, "1.23"),
        (1.235, 2, "1.24"),
        (-0.5, 0, "-0"),
        (12, 2, "12.00"),
        (np.float32(0.25), 3, "0.250"),
        (np.int64(7), 1, "7.0"),
        (Fraction(1, 3), 3, "0.333"),
        (1e6, 1, "1000000.0"),
    ],
)
def test_fixed_point(value, digits, text):
    assert format_number(value, digits) == text


@pytest.mark.parametrize(
    "value,text",
    [
        (0.001234, "0.00123"),
        (0.5, "0.5"),
        (12.345, "12.3"),
        (999.4, "999"),
        (999.6, "1e+03"),
        (1000.0, "1000"),
        (1234.5, "1234"),
        (-98765.4, "-98765"),
        (1e-5, "1e-05"),
        (5, "5"),
    ],
)
def test_significant_digits_with_whole_numbers_from_ten_to_the_digits(value, text):
    # the cut-off is on the value, not on the rounded text: 999.6 rounds to three figures
    assert format_number(value, 3, significant=True) == text


@pytest.mark.parametrize(
    "value",
    [math.nan, math.inf, -math.inf, np.float64("nan"), None, "1.0", True, [1.0], complex(1, 0)],
)
def test_no_value_gives_the_placeholder(value):
    assert format_number(value) == "n/a"
    assert format_number(value, 3, significant=True, missing="–") == "–"
    assert format_number(value, missing="-") == "-"
