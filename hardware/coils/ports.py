"""Serial-port discovery for the coil controller (``serial.tools.list_ports``), no hard-coded
ports: ``"auto"`` picks the one attached Arduino Mega 2560 (or a common USB-serial clone)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from serial.tools import list_ports

from hardware.protocols import DeviceFault

KNOWN_BOARDS: dict[tuple[int, int], str] = {
    (0x2341, 0x0042): "Arduino Mega 2560 R3",
    (0x2341, 0x0010): "Arduino Mega 2560",
    (0x2A03, 0x0042): "Arduino.org Mega 2560",
    (0x1A86, 0x7523): "CH340 USB-serial (Mega clone)",
    (0x0403, 0x6001): "FTDI FT232R USB-serial",
}


@dataclass(frozen=True, slots=True)
class PortInfo:
    device: str
    description: str
    vid: int | None
    pid: int | None
    board: str | None

    def __str__(self) -> str:
        ids = f"{self.vid:04x}:{self.pid:04x}" if self.vid is not None and self.pid else "-"
        return f"{self.device}  [{ids}]  {self.board or self.description}"


def list_serial_ports() -> list[PortInfo]:
    """Every serial port the OS reports, known coil-controller boards marked."""
    ports = []
    for p in sorted(list_ports.comports(), key=lambda p: p.device):
        board = KNOWN_BOARDS.get((p.vid, p.pid)) if p.vid is not None else None
        ports.append(PortInfo(p.device, p.description or "", p.vid, p.pid, board))
    return ports


def find_controller_port() -> str:
    """The single attached known board; :class:`DeviceFault` if there is none or several."""
    boards = [p for p in list_serial_ports() if p.board is not None]
    if len(boards) == 1:
        return boards[0].device
    if not boards:
        raise DeviceFault("no Arduino coil controller found (set serial.port in the rig config)")
    names = ", ".join(p.device for p in boards)
    raise DeviceFault(f"several candidate boards ({names}); set serial.port in the rig config")


def port_resolver(spec: str | Callable[[], str]) -> Callable[[], str]:
    """``"auto"`` → discovery on every (re)connect; a path → that path; a callable as is."""
    if callable(spec):
        return spec
    if spec == "auto":
        return find_controller_port
    return lambda: spec
