"""Python's garbage collection between ticks (nidmpc.loop.collector.PacedCollector)."""

from __future__ import annotations

import gc
import weakref

import pytest

from nidmpc.loop.collector import PacedCollector


class Node:
    """One half of a reference cycle: freed only by the collector."""

    def __init__(self) -> None:
        self.other: Node | None = None


def cycle(alive: weakref.WeakSet[Node]) -> None:
    a, b = Node(), Node()
    a.other, b.other = b, a
    alive.add(a)


def test_collection_is_off_inside_and_restored_after() -> None:
    assert gc.isenabled() and gc.get_freeze_count() == 0
    with PacedCollector(0.033):
        assert not gc.isenabled()
        assert gc.get_freeze_count() > 0  # the set-up's objects are never scanned again
    assert gc.isenabled() and gc.get_freeze_count() == 0
    gc.disable()
    try:
        with PacedCollector(0.033):
            pass
        assert not gc.isenabled()  # as it was
    finally:
        gc.enable()


def test_a_callers_freeze_is_left_as_it_was() -> None:
    gc.freeze()
    frozen = gc.get_freeze_count()
    try:
        with PacedCollector(0.033):
            assert gc.get_freeze_count() == frozen
        assert gc.get_freeze_count() == frozen
    finally:
        gc.unfreeze()


def test_cyclic_garbage_is_freed_between_ticks_and_memory_stays_bounded() -> None:
    alive: weakref.WeakSet[Node] = weakref.WeakSet()
    with PacedCollector(0.033) as collector:
        for _ in range(500):
            for _ in range(500):  # 1000 objects: past the young generation's threshold (700)
                cycle(alive)
            assert len(alive) == 500  # nothing freed inside a tick
            collector.idle(0.03)
            assert len(alive) == 0
    assert collector.collections == [450, 49, 1] and collector.forced == 0


def test_no_slack_no_collection_until_max_skips() -> None:
    alive: weakref.WeakSet[Node] = weakref.WeakSet()
    with PacedCollector(0.033, max_skips=5) as collector:
        generations = []
        for _ in range(10):
            cycle(alive)
            generations.append(collector.idle(0.001))  # 3 % of the period left
    assert generations == [None] * 4 + [0] + [None] * 4 + [0]
    assert collector.forced == 2 and len(alive) == 0


def test_without_slack_old_garbage_is_freed_too() -> None:
    # Cycles kept alive across several collections (so promoted to the older generations), then
    # dropped, on a loop that never has slack: the forced collections follow the schedule.
    alive: weakref.WeakSet[Node] = weakref.WeakSet()
    kept: list[Node] = []
    with PacedCollector(0.033, max_skips=1, middle_every=3, old_every=9) as collector:
        for tick in range(60):
            kept.append(Node())
            kept[-1].other = kept[-1]
            alive.add(kept[-1])
            if tick % 6 == 5:
                kept.clear()  # garbage now, promoted past the young generation
            collector.idle(0.0)
            assert len(alive) <= 16
    assert collector.forced == 60 and collector.collections[2] == 6


@pytest.mark.parametrize(
    ("options", "name"),
    [
        ({"period": 0.0}, "period"),
        ({"min_slack": 1.0}, "min_slack"),
        ({"middle_every": 0}, "middle_every"),
        ({"old_every": 0}, "old_every"),
        ({"max_skips": 0}, "max_skips"),
    ],
)
def test_bad_settings_name_the_setting(options: dict[str, float], name: str) -> None:
    values: dict[str, float] = {"period": 0.033, **options}
    period = values.pop("period")
    with pytest.raises(ValueError, match=name):
        PacedCollector(period, **values)  # type: ignore[arg-type]
