"""The recorders' hand-off queue: never blocks, drops and counts when full, finishes once."""

from __future__ import annotations

import threading

from backend.recording.drain import Drain


def test_full_queue_drops_and_counts_then_close_drains_in_order_and_finishes() -> None:
    started, release = threading.Event(), threading.Event()
    handled: list[int] = []
    finished: list[str] = []

    def handle(item: int) -> None:
        started.set()
        release.wait(5)  # hold the thread on the first item
        handled.append(item)

    drain: Drain[int] = Drain("test-drain", 2, handle, lambda: finished.append("done"))
    drain.put(0)
    assert started.wait(5)
    for item in range(1, 6):  # the queue holds 2 while item 0 is being handled
        drain.put(item)
    assert drain.dropped == 3
    release.set()
    drain.close()
    assert handled == [0, 1, 2] and finished == ["done"]
