"""The driver's argument checks: each bad value is refused with its name and what it got."""

from __future__ import annotations

import math

import pytest

from nidmpc.driver import checks


@pytest.mark.parametrize("bad", [0, -1.0, math.nan, math.inf, True, "1", None, 1j])
def test_positive_refuses_and_names_the_argument(bad: object) -> None:
    with pytest.raises(ValueError, match=r"^timeout must be a positive number of seconds, got "):
        checks.positive("timeout", bad, " of seconds")


@pytest.mark.parametrize("bad", [-1e-9, math.nan, -math.inf, math.inf, False, "0"])
def test_non_negative_refuses_and_names_the_argument(bad: object) -> None:
    with pytest.raises(ValueError, match=r"^backoff must be a non-negative number, got "):
        checks.non_negative("backoff", bad)


@pytest.mark.parametrize("bad", [-1, 1.0, True, "2"])
def test_count_refuses_and_names_the_argument(bad: object) -> None:
    with pytest.raises(ValueError, match=r"^retries must be a non-negative integer, got "):
        checks.count("retries", bad)


def test_good_values_come_back_as_their_type() -> None:
    assert checks.positive("t", 2) == 2.0 and isinstance(checks.positive("t", 2), float)
    assert checks.non_negative("t", 0) == 0.0
    assert checks.count("n", 0) == 0
