"""The flow a protocol sets per trial (``flow_ul_min``; the paper's Fig. 8G, two syringe
pumps setting the flow through the channel): the small port the protocol runner calls, which
a pump device satisfies."""

from __future__ import annotations

from concurrent.futures import Future
from typing import Any, Protocol


class FlowSetter(Protocol):
    """Sets the channel's flow rate [µL/min] before a trial (the paper's Fig. 8G: syringe
    pumps); a pump device's ``set_flow`` satisfies it.  It may raise to refuse."""

    def set_flow(self, ul_min: float) -> None: ...


class NoPump:
    """The flow setter of a rig without a pump: a no-op.  The manager refuses a protocol
    that sets a flow on such a rig (422), so no trial's flow is ever lost here."""

    def set_flow(self, ul_min: float) -> None:
        return None


class QueuedPump(Protocol):
    """A pump whose calls run on its own thread (:class:`backend.loop.pump_control.PumpControl`):
    ``set_flow`` queues the rate and returns a future of the pump's answer."""

    def set_flow(self, rate_ul_min: float, client: str | None = None) -> Future[Any]: ...

    def check_rate(self, rate_ul_min: float) -> None: ...


class PumpFlow:
    """The flow setter on the rig's pump: a trial starts only once the pump has taken the
    rate, and a pump that refuses (or is silent for ``answer_s`` [s]) raises, which stops the
    protocol rather than run a trial at the wrong flow."""

    def __init__(self, pump: QueuedPump, answer_s: float = 10.0) -> None:
        self.pump, self.answer_s = pump, answer_s

    def set_flow(self, ul_per_min: float) -> None:
        self.pump.set_flow(ul_per_min, "protocol").result(timeout=self.answer_s)

    def stop(self) -> None:
        """Stop the flow (a rate of 0), waiting for the pump's answer."""
        self.set_flow(0.0)

    def problems(self, rates: list[float]) -> list[str]:
        """Why the pump would refuse some of ``rates`` [µL/min] (checked before a protocol
        starts, so none of its trials fails on a rate the rig cannot pump)."""
        out = []
        for rate in rates:
            try:
                self.pump.check_rate(rate)
            except ValueError as exc:
                out.append(str(exc))
        return out
