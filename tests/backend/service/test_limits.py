"""The limits' small parts, on a fake clock: token buckets and the penalty box."""

from __future__ import annotations

from backend.service.limits import PenaltyBox, TokenBucket


class Clock:
    def __init__(self) -> None:
        self.t = 100.0

    def __call__(self) -> float:
        return self.t


def test_a_token_bucket_spends_its_burst_then_refills_at_its_rate() -> None:
    clock = Clock()
    bucket = TokenBucket(rate=4.0, burst=3.0, clock=clock)
    assert [bucket.take() for _ in range(4)] == [True, True, True, False]
    clock.t += 0.25  # one token back
    assert bucket.take() and not bucket.take()
    clock.t += 60.0  # never more than the burst
    assert bucket.available() == 3.0
    assert not bucket.take(4.0) and bucket.take(3.0)


def test_the_penalty_box_bars_an_address_for_its_time_only() -> None:
    clock = Clock()
    box = PenaltyBox(clock)
    box.bar("10.0.0.1", 10.0)
    assert box.barred("10.0.0.1") and not box.barred("10.0.0.2")
    clock.t += 9.9
    assert box.barred("10.0.0.1")
    clock.t += 0.1
    assert not box.barred("10.0.0.1")
    box.bar("10.0.0.1", 5.0)  # barred again: the new time counts
    clock.t += 4.0
    assert box.barred("10.0.0.1")


def test_the_penalty_box_forgets_the_oldest_bars_first_when_full() -> None:
    box = PenaltyBox(Clock())
    for i in range(PenaltyBox.MAX_KEYS + 10):
        box.bar(f"a{i}", 60.0)
    assert not box.barred("a0") and not box.barred("a9")
    assert box.barred("a10") and box.barred(f"a{PenaltyBox.MAX_KEYS + 9}")
