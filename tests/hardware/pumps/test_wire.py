"""The NE-1000 basic-mode wire format: numbers in 4 digits, rates in the units that keep the
most of them, and replies parsed into prompts, alarms and errors."""

from __future__ import annotations

import pytest
from hypothesis import given
from hypothesis import strategies as st

from hardware.pumps.wire import (
    Prompt,
    WireError,
    encode,
    format_number,
    format_rate,
    parse,
    parse_rate,
)


@pytest.mark.parametrize(
    ("value", "text"),
    [(4.78, "4.780"), (14.43, "14.43"), (26.594, "26.59"), (288.0, "288.0"), (1234, "1234")],
)
def test_numbers_have_at_most_four_digits(value: float, text: str) -> None:
    assert format_number(value) == text


RATES = [(4.8, ("4.800", "UM")), (0.05, ("3.000", "UH")), (12000.0, ("12.00", "MM")),
         (-2.5, ("2.500", "UM"))]  # fmt: skip


@pytest.mark.parametrize(("rate", "text"), RATES)
def test_rates_pick_the_units_with_the_most_digits(rate: float, text: tuple[str, str]) -> None:
    assert format_rate(rate) == text


@given(st.floats(1e-3, 9.0e6))
def test_a_formatted_rate_reads_back_within_its_precision(rate: float) -> None:
    number, units = format_rate(rate)
    assert parse_rate(number + units) == pytest.approx(rate, rel=6e-3)


def test_a_rate_that_cannot_be_written_is_refused() -> None:
    for bad in (0.0, float("nan"), float("inf"), 1e9):
        with pytest.raises(ValueError):
            format_rate(bad)


def test_replies_parse_into_prompt_alarm_and_error() -> None:
    assert encode(3, "RAT", "4.800", "UM") == b"3RAT4.800UM\r"
    ok = parse(b"00INE1000V3.928")
    assert (ok.address, ok.prompt, ok.data) == (0, Prompt.INFUSING, "NE1000V3.928")
    assert ok.problem is None
    assert ok.prompt is not None and ok.prompt.pumping
    alarm = parse(b"12A?S")
    assert (alarm.address, alarm.prompt, alarm.alarm) == (12, None, "S")
    assert alarm.problem == "alarm S: pump motor stalled"
    refused = parse(b"00S?OOR")
    assert refused.prompt is Prompt.STOPPED and refused.problem == "?OOR: command data out of range"
    assert parse(b"00S?").problem == "?: command not recognised"
    for bad in (b"", b"0S", b"xxS", b"00Z", b"00A", "00S\u00e9".encode()):
        with pytest.raises(WireError):
            parse(bad)
