"""The flow a protocol sets per trial (``flow_ul_min``; the paper's Fig. 8G, two syringe
pumps setting the flow through the channel): the small port the protocol runner calls, which
a pump device satisfies."""

from __future__ import annotations

from typing import Protocol


class FlowSetter(Protocol):
    """Sets the channel's flow rate [µL/min] before a trial (the paper's Fig. 8G: syringe
    pumps); a pump device's ``set_flow`` satisfies it.  It may raise to refuse."""

    def set_flow(self, ul_min: float) -> None: ...


class NoPump:
    """The flow setter of a rig without a pump: a no-op.  The manager refuses a protocol
    that sets a flow on such a rig (422), so no trial's flow is ever lost here."""

    def set_flow(self, ul_min: float) -> None:
        return None
