"""A fake NE-1000 syringe pump on the master side of a pty: the slave's path is the 'port'.

It speaks the basic-mode subset of :mod:`hardware.pumps.wire` from its own thread: the status
query, ``VER``, ``DIA``, ``RAT`` (with units, limited by the syringe's diameter as the real
pump's rate range is), ``DIR``, ``VOL``, ``RUN`` and ``STP`` (a first ``STP`` while pumping
pauses, a second stops), ``?`` for anything else.  Knobs for the fault tests: ``silent`` (it
reads and never answers), ``drop_first`` (it ignores the first command, as a pump after
power-up may), ``alarm`` (the next reply is that alarm, and the pump stops) and ``unplug``.
"""

from __future__ import annotations

import math
import os
import re
import select
import threading
from dataclasses import dataclass, field

from hardware.pumps.wire import RATE_UNITS

#: The plunger's speed range [mm/min] (so the rate range is this × the syringe's area).
PLUNGER_MM_MIN = (3.78e-5, 45.9)
_RATE = re.compile(r"^(\d*\.?\d+)(UM|MM|UH|MH)?$")


@dataclass
class PumpState:
    diameter_mm: float = 26.59
    rate: float = 1.0  # in ``units``
    units: str = "UM"
    direction: str = "INF"
    volume: str = "0"
    prompt: str = "S"
    commands: list[str] = field(default_factory=list)

    @property
    def rate_ul_min(self) -> float:
        return self.rate / RATE_UNITS[self.units]

    @property
    def flow_ul_min(self) -> float:
        """What it pumps now [µL/min]: signed by direction, 0 unless pumping."""
        if self.prompt not in ("I", "W"):
            return 0.0
        return self.rate_ul_min * (1.0 if self.prompt == "I" else -1.0)

    def rate_range(self) -> tuple[float, float]:
        area = math.pi * (self.diameter_mm / 2) ** 2  # [mm²]; mm³/min = µL/min
        return area * PLUNGER_MM_MIN[0], area * PLUNGER_MM_MIN[1]


class FakeNE1000:
    """See the module docstring.  ``state`` is what the pump holds (read it under ``lock``)."""

    def __init__(self, address: int = 0, banner: str = "NE1000V3.928") -> None:
        self.address, self.banner = address, banner
        self.state = PumpState()
        self.lock = threading.Lock()
        self.silent = False
        self.drop_first = False
        self.alarm: str | None = None
        self.master, self.slave = os.openpty()
        self.path = os.ttyname(self.slave)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._serve, name="fake-ne1000", daemon=True)
        self._thread.start()

    def unplug(self) -> None:
        """Stop answering for good and close both ends of the pty."""
        self._stop.set()
        self._thread.join(5.0)
        for fd in (self.master, self.slave):
            if fd >= 0:
                os.close(fd)
        self.master = self.slave = -1

    def _serve(self) -> None:
        buffer = b""
        while not self._stop.is_set():
            ready, _, _ = select.select([self.master], [], [], 0.05)
            if not ready:
                continue
            try:
                buffer += os.read(self.master, 256)
            except OSError:
                return
            while b"\r" in buffer:
                line, buffer = buffer.split(b"\r", 1)
                reply = self._handle(line.decode("ascii", "replace"))
                if reply is not None:
                    os.write(self.master, b"\x02" + reply.encode("ascii") + b"\x03")

    def _handle(self, line: str) -> str | None:
        text = re.sub(r"\s", "", line).upper()
        digits = re.match(r"^\d{0,2}", text)
        addr_text = digits.group(0) if digits else ""
        address = int(addr_text) if addr_text else 0
        body = text[len(addr_text) :]
        with self.lock:
            self.state.commands.append(body)
            if address != self.address or self.silent:
                return None
            if self.drop_first:
                self.drop_first = False
                return None
            if self.alarm is not None:
                code, self.alarm = self.alarm, None
                self.state.prompt = "S"
                return f"{self.address:02d}A?{code}"
            data = self._execute(body[:3], body[3:])
            return f"{self.address:02d}{self.state.prompt}{data}"

    def _execute(self, command: str, param: str) -> str:
        s = self.state
        pumping = s.prompt in ("I", "W")
        if command == "":
            return ""
        if command == "VER":
            return self.banner
        if command == "DIA":
            if not param:
                return f"{s.diameter_mm:g}"
            if pumping:
                return "?NA"
            value = float(param)
            if not 0.1 <= value <= 80.0:
                return "?OOR"
            s.diameter_mm = value
            return ""
        if command == "RAT":
            return self._rate(param)
        if command == "DIR":
            if not param:
                return s.direction
            if param not in ("INF", "WDR", "REV"):
                return "?OOR"
            if param == "REV":
                param = "WDR" if s.direction == "INF" else "INF"
            s.direction = param
            return ""
        if command == "VOL":
            s.volume = param or s.volume
            return "" if param else s.volume
        if command == "RUN":
            s.prompt = "I" if s.direction == "INF" else "W"
            return ""
        if command == "STP":
            s.prompt = "P" if pumping else "S"
            return ""
        return "?"

    def _rate(self, param: str) -> str:
        s = self.state
        if not param:
            return f"{s.rate:.3f}{s.units}"
        found = _RATE.match(param)
        if found is None:
            return "?OOR"
        value, units = float(found[1]), found[2] or s.units
        low, high = s.rate_range()
        if not low <= value / RATE_UNITS[units] <= high:
            return "?OOR"
        s.rate, s.units = value, units
        return ""
