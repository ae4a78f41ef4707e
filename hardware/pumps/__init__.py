"""Syringe pumps (each implements :class:`hardware.protocols.Pump`): the New Era NE-1000
family over RS-232 (:mod:`.ne1000`, its wire format in :mod:`.wire`)."""

from hardware.pumps.ne1000 import Identity, NE1000Pump, PumpTiming

__all__ = ["Identity", "NE1000Pump", "PumpTiming"]
