"""``SimCoils``: simulated Helmholtz coils (implements :class:`hardware.protocols.CoilDriver`).

``apply`` hands the rotating-field parameters to the shared :class:`World`, whose robot rolls
according to them from the next step on (the firmware would synthesise the sinusoids of
Algorithm 2; the world needs only α, β, f, B0).  ``zero`` switches the field off.  For safety
tests it records ``last_command``, counts ``zero_count`` and can be told to fail:
``fail_apply`` / ``fail_zero`` make the next calls raise :class:`DeviceFault` (a failing
``zero`` leaves the field as it was, as a dead serial link would).
"""

from __future__ import annotations

from hardware.protocols import DeviceFault, FieldCommand
from hardware.sim.world import World

__all__ = ["SimCoils"]


class SimCoils:
    """Coil driver acting on ``world``."""

    def __init__(self, world: World) -> None:
        self.world = world
        self.last_command: FieldCommand = FieldCommand.off()
        self.apply_count = 0
        self.zero_count = 0
        self.fail_apply = False
        self.fail_zero = False
        self.closed = False

    def apply(self, command: FieldCommand) -> None:
        if self.closed:
            raise DeviceFault("coil driver closed")
        if self.fail_apply:
            raise DeviceFault("simulated fault in apply()")
        self.world.apply(command)
        self.last_command = command
        self.apply_count += 1

    def zero(self) -> None:
        self.zero_count += 1
        if self.fail_zero:
            raise DeviceFault("simulated fault in zero()")
        self.world.apply(FieldCommand.off())
        self.last_command = FieldCommand.off()

    def close(self) -> None:
        """Zero the field (best effort) and refuse further commands."""
        if not self.closed:
            try:
                self.zero()
            finally:
                self.closed = True
