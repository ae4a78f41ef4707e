"""The New Era NE-1000 family's RS-232 *basic mode* protocol: commands out, replies in.

What this module implements, from the NE-1000 / NE-500 / NE-4000 user manuals ("RS-232
Protocol: Basic Mode" and "RS-232 Command Set"; New Era Pump Systems, publication #1200):

* A command is ``[address] <command> [parameters] <CR>``: the address 0–99, a three-letter
  command, its parameters; spaces are ignored and text is upper-cased by the pump.  The pump
  answers every command it receives at its address, and only then (master–slave).
* A reply is ``<STX> <address: 2 digits> <prompt> [data] <ETX>`` (STX 0x02, ETX 0x03).  The
  prompt is the pump's state: ``I`` infusing, ``W`` withdrawing, ``X`` purging, ``S``
  stopped, ``P`` paused, ``T`` timed pause, ``U`` waiting for a trigger.  An alarm replaces
  the prompt with ``A?`` and a code: ``R`` reset (power interrupted), ``S`` motor stalled,
  ``T`` safe-mode communications timeout, ``E`` pumping-program error, ``O`` program phase
  out of range; the alarm reply acknowledges it.  A refused command puts ``?`` (not
  recognised), ``?NA`` (not applicable now), ``?OOR`` (data out of range), ``?COM`` (invalid
  packet) or ``?IGN`` (ignored: a new phase started) in the data.
* Numbers have at most 4 digits plus a decimal point, with at most 3 decimals.
* The subset used here: ``VER`` (the model and firmware, e.g. ``NE1000V3.928``), ``DIA``
  (syringe inside diameter [mm]), ``RAT`` (rate with units ``UM`` µL/min, ``MM`` mL/min,
  ``UH`` µL/h, ``MH`` mL/h), ``DIR`` (``INF``, ``WDR``), ``VOL`` (0: pump until stopped),
  ``RUN``, ``STP`` and the empty command (a status query).

Safe mode (binary packets with a CRC and a communications watchdog), multi-phase programs and
the rest of the command set are not implemented.  Pure functions, no I/O.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import StrEnum

STX, ETX, CR = b"\x02", b"\x03", b"\r"

#: Rate units and how many of them make one µL/min (µL/min first: it wins a tie).
RATE_UNITS: dict[str, float] = {"UM": 1.0, "UH": 60.0, "MM": 0.001, "MH": 0.06}


class Prompt(StrEnum):
    INFUSING = "I"
    WITHDRAWING = "W"
    PURGING = "X"
    STOPPED = "S"
    PAUSED = "P"
    TIMED_PAUSE = "T"
    WAITING = "U"

    @property
    def pumping(self) -> bool:
        return self in (Prompt.INFUSING, Prompt.WITHDRAWING, Prompt.PURGING)


ALARMS: dict[str, str] = {
    "R": "pump was reset (power interrupted)",
    "S": "pump motor stalled",
    "T": "safe-mode communications timed out",
    "E": "pumping program error",
    "O": "pumping program phase out of range",
}
ERRORS: dict[str, str] = {
    "": "command not recognised",
    "NA": "command not applicable now",
    "OOR": "command data out of range",
    "COM": "invalid communications packet",
    "IGN": "command ignored (a new phase started)",
}


class WireError(ValueError):
    """A reply that is not in the protocol's syntax."""


@dataclass(frozen=True, slots=True)
class Reply:
    """One parsed reply: the pump's address, its prompt (None in alarm), the data, and the
    alarm code or the error code if there is one."""

    address: int
    prompt: Prompt | None
    data: str = ""
    alarm: str | None = None
    error: str | None = None

    @property
    def problem(self) -> str | None:
        """What went wrong, in words, or None."""
        if self.alarm is not None:
            return f"alarm {self.alarm}: {ALARMS.get(self.alarm, 'unknown alarm')}"
        if self.error is not None:
            return f"?{self.error}: {ERRORS.get(self.error, 'unknown error')}"
        return None


def encode(address: int, command: str, *params: str) -> bytes:
    """``<address><command><params><CR>`` in ASCII."""
    if not 0 <= address <= 99:
        raise ValueError(f"pump address must be 0-99, not {address}")
    return f"{address}{command}{''.join(params)}".encode("ascii") + CR


def parse(frame: bytes) -> Reply:
    """One reply's bytes between STX and ETX (both excluded)."""
    try:
        text = frame.decode("ascii")
    except UnicodeDecodeError as exc:
        raise WireError(f"reply is not ASCII: {frame!r}") from exc
    if len(text) < 3 or not text[:2].isdigit():
        raise WireError(f"reply lacks an address and a prompt: {text!r}")
    address, prompt, data = int(text[:2]), text[2], text[3:]
    if prompt == "A":
        if not data.startswith("?") or len(data) < 2:
            raise WireError(f"malformed alarm: {text!r}")
        return Reply(address, None, data, alarm=data[1:])
    try:
        state = Prompt(prompt)
    except ValueError:
        raise WireError(f"unknown prompt {prompt!r} in {text!r}") from None
    if data.startswith("?"):
        return Reply(address, state, data, error=data[1:])
    return Reply(address, state, data)


def format_number(value: float) -> str:
    """``value`` ≥ 0 in at most 4 significant digits and 3 decimals; ValueError above 9999."""
    if not (math.isfinite(value) and value >= 0):
        raise ValueError(f"not a non-negative number: {value}")
    for decimals in (3, 2, 1, 0):
        text = f"{value:.{decimals}f}"
        if len(text.replace(".", "")) <= 4:
            return text
    raise ValueError(f"{value} has more than 4 digits")


def format_rate(ul_per_min: float) -> tuple[str, str]:
    """The rate's magnitude as (number, units), in the units that keep the most digits."""
    rate = abs(ul_per_min)
    if not (math.isfinite(rate) and rate > 0):
        raise ValueError(f"a rate must be a finite non-zero number of µL/min, not {ul_per_min}")
    best: tuple[int, str, str] | None = None
    for units, per_ul_min in RATE_UNITS.items():
        try:
            text = format_number(rate * per_ul_min)
        except ValueError:
            continue  # too many digits in these units
        digits = len(text.replace(".", "").lstrip("0"))
        if float(text) > 0 and (best is None or digits > best[0]):
            best = (digits, text, units)
    if best is None:
        raise ValueError(f"{ul_per_min} µL/min cannot be written in the pump's units")
    return best[1], best[2]


def parse_rate(data: str) -> float:
    """A ``RAT`` query's answer (``4.800UM``) in µL/min."""
    units = data[-2:]
    if units not in RATE_UNITS:
        raise WireError(f"unknown rate units in {data!r}")
    try:
        return float(data[:-2]) / RATE_UNITS[units]
    except ValueError:
        raise WireError(f"malformed rate {data!r}") from None
