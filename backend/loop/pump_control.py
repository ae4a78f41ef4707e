"""The rig's syringe pump behind a thread of its own (issue #20): every call to the
:class:`~hardware.protocols.Pump` is made there, so a pump that answers slowly or not at all
never holds up the loop, a request or the E-stop.

* :meth:`PumpControl.set_flow` queues a rate [µL/min] and returns a future of the pump's
  status: refused while the E-stop is latched (checked again when the job runs, so a rate
  queued before an E-stop never runs after it) and outside ``±max_rate_ul_min``.
* :meth:`PumpControl.stop_soon` is the E-stop's: it queues a stop and returns at once (a
  queue put, no lock held by pump I/O); :meth:`PumpControl.close` stops the pump and waits
  for it, for shutdown.
* When idle the thread polls the pump's status every ``poll_s``, so a pump that stops
  answering, or raises an alarm, is found even when nobody is setting a flow.  Each change
  of health is one event (``pump_fault``, ``pump_recovered``), every stop on E-stop or
  shutdown is one (``pump_stopped``), and ``subscribe`` tells listeners (the protocol
  runner) the status at each change of health.
"""

from __future__ import annotations

import contextlib
import logging
import math
import queue
import threading
from collections.abc import Callable
from concurrent.futures import Future

from backend.loop.status import ActionRejected
from backend.messages import EventKind, RecordEvent, Severity
from hardware.protocols import Pump, PumpFault, PumpStatus, mean_flow_speed

log = logging.getLogger(__name__)
#: The idle pump's status is read this often [s].
POLL_S = 2.0
#: Longest ``close`` waits for the pump to stop [s].
CLOSE_TIMEOUT_S = 5.0


PumpListener = Callable[[PumpStatus], None]
Job = Callable[[], None]


class PumpControl:
    """``pump`` on its own thread; see the module docstring.  ``estop`` says whether the
    E-stop is latched; ``channel_area_um2`` (None: unknown) turns a rate into ū."""

    def __init__(
        self,
        pump: Pump,
        event: RecordEvent,
        estop: Callable[[], bool],
        max_rate_ul_min: float,
        channel_area_um2: float | None = None,
        poll_s: float = POLL_S,
    ) -> None:
        self.pump, self._event, self._estop = pump, event, estop
        self.max_rate_ul_min, self.channel_area_um2 = max_rate_ul_min, channel_area_um2
        self._poll_s = poll_s
        self._jobs: queue.SimpleQueue[Job | None] = queue.SimpleQueue()
        self._status = PumpStatus(0.0, False)
        self._listeners: list[PumpListener] = []
        self._lock = threading.Lock()  # guards the listeners
        self._closed = False
        self._thread = threading.Thread(target=self._run, name="pump", daemon=True)

    def start(self) -> None:
        self._jobs.put(self._poll)  # the pump's own state first
        self._thread.start()

    # -- any thread --------------------------------------------------------------------------

    @property
    def status(self) -> PumpStatus:
        """The pump's last known status (never waits on the pump)."""
        return self._status

    def mean_speed_um_s(self, rate_ul_min: float) -> float | None:
        """The channel's mean flow speed ū [µm/s] at a rate, when its cross-section is known."""
        area = self.channel_area_um2
        return None if area is None else mean_flow_speed(rate_ul_min, area)

    def check_rate(self, rate_ul_min: float) -> None:
        """ValueError (with the reason) unless the rate is finite and within the rig's limit."""
        limit = self.max_rate_ul_min
        if not (math.isfinite(rate_ul_min) and abs(rate_ul_min) <= limit):
            raise ValueError(f"flow rate {rate_ul_min} µL/min is outside ±{limit:g} µL/min")

    def set_flow(self, rate_ul_min: float, client: str | None = None) -> Future[PumpStatus]:
        """Queue ``rate_ul_min`` [µL/min] (0 stops); ValueError out of range, ActionRejected
        while the E-stop is latched or after close.  The future fails with PumpFault when the
        pump refuses or does not answer."""
        self.check_rate(rate_ul_min)
        self._refuse_if_stopped()
        fut: Future[PumpStatus] = Future()

        def job() -> None:
            if self._estop():  # latched after this was queued: never pump after an E-stop
                fut.set_exception(ActionRejected("E-stop is latched: clear it first"))
                return
            try:
                self.pump.set_flow(rate_ul_min)
            except PumpFault as exc:
                self._record(self.pump.status())
                fut.set_exception(exc)
                return
            except Exception as exc:  # a driver bug: the caller hears of it, the thread lives
                fut.set_exception(exc)
                raise
            fut.set_result(self._record(self.pump.status()))

        self._jobs.put(job)
        return fut

    def stop_soon(self, why: str = "E-stop") -> None:
        """Queue a stop and return at once: safe on the E-stop path (it never waits)."""
        if not self._closed:
            self._jobs.put(lambda: self._stop(why))

    def subscribe(self, listener: PumpListener) -> Callable[[], None]:
        """Call ``listener`` (on the pump thread: be quick) with the status at each change of
        health; returns the function that unsubscribes it."""
        with self._lock:
            self._listeners.append(listener)

        def unsubscribe() -> None:
            with self._lock:
                if listener in self._listeners:
                    self._listeners.remove(listener)

        return unsubscribe

    def close(self, timeout: float = CLOSE_TIMEOUT_S) -> None:
        """Stop the pump (shutdown), waiting at most ``timeout`` [s], and end the thread."""
        if self._closed:
            return
        self._closed = True
        if not self._thread.is_alive():
            self._stop("shutdown")
            return
        self._jobs.put(lambda: self._stop("shutdown"))
        self._jobs.put(None)
        self._thread.join(timeout)
        if self._thread.is_alive():
            log.error("the pump did not stop within %.1f s of shutdown", timeout)

    def _refuse_if_stopped(self) -> None:
        if self._closed:
            raise ActionRejected("the pump is shut down")
        if self._estop():
            raise ActionRejected("E-stop is latched: clear it first")

    # -- the pump thread ---------------------------------------------------------------------

    def _run(self) -> None:
        while True:
            try:
                job = self._jobs.get(timeout=self._poll_s)
            except queue.Empty:
                job = self._poll
            if job is None:
                return
            try:
                job()
            except Exception:  # a broken job must never end the pump's thread
                log.exception("pump job failed")

    def _poll(self) -> None:
        self._record(self.pump.status())

    def _stop(self, why: str) -> None:
        try:
            self.pump.stop()
        except PumpFault as exc:
            status = self._record(self.pump.status())
            message = f"the pump did not stop on {why}: {exc}"
            self._event(EventKind.PUMP_FAULT, Severity.ERROR, message, fault=status.fault)
            return
        self._record(self.pump.status())
        severity = Severity.WARNING if why == "E-stop" else Severity.INFO
        self._event(EventKind.PUMP_STOPPED, severity, f"pump stopped on {why}", why=why)

    def _record(self, status: PumpStatus) -> PumpStatus:
        """Keep ``status``; a change of health is an event and goes to the listeners."""
        before, self._status = self._status, status
        if status.ok == before.ok:
            return status
        if status.ok:
            self._event(EventKind.PUMP_RECOVERED, Severity.INFO, "the pump answers again")
        else:
            message = f"pump fault: {status.fault}"
            log.error("%s", message)
            self._event(EventKind.PUMP_FAULT, Severity.ERROR, message, fault=status.fault)
        with self._lock:
            listeners = list(self._listeners)
        for listener in listeners:
            with contextlib.suppress(Exception):  # a broken listener never breaks the pump
                listener(status)
        return status
