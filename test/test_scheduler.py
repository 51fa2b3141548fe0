"""The simulator's pacing, apart from ROS (lar_sim.simulation.scheduler)."""

from __future__ import annotations

from lar_sim.simulation.scheduler import LockstepGate, RealtimePacer


def test_realtime_pacer_keeps_pace_catches_up_and_slips():
    p = RealtimePacer(period=0.01, real_time_factor=1.0, max_catchup=5)
    p.start(100.0)
    k = 0
    for i in range(1, 11):  # on time: one period per tick
        n = p.due(100.0 + i * 0.01 + 1e-6, k)
        assert n == 1
        k += n
    assert p.deadline_misses == 0 and p.slipped == 0
    n = p.due(100.0 + 0.13 + 1e-6, k)  # 30 ms late: 3 periods due, 2 missed deadlines
    assert n == 3 and p.deadline_misses == 2
    k += n
    n = p.due(100.0 + 0.33 + 1e-6, k)  # 200 ms stall: 20 due, 5 computed, 15 given up
    assert n == 5 and p.slipped == 15 and p.deadline_misses == 2 + 19
    k += n
    assert p.due(100.0 + 0.34 + 1e-6, k) == 1  # the slipped periods are not owed any more


def test_realtime_pacer_at_twice_real_time():
    p = RealtimePacer(period=0.01, real_time_factor=2.0, max_catchup=5)
    p.start(0.0)
    assert p.due(0.01 + 1e-9, 0) == 2  # 10 ms of wall time is 20 ms simulated


def test_lockstep_gate_waits_for_all_drops_the_silent_and_takes_them_back():
    g = LockstepGate(n=3, timeout=2.0)
    assert not g.answer(0)  # not waiting yet: an answer does not step
    g.open(10.0)
    assert not g.answer(0) and not g.answer(2)
    assert g.overdue(11.0) == set()  # within the timeout
    assert g.answer(1)  # all three answered: step
    g.close()
    g.open(20.0)
    g.answer(0)
    g.answer(1)
    assert g.overdue(22.5) == {2} and g.active == {0, 1}  # tether 3 silent: dropped
    g.close()
    g.open(23.0)
    assert not g.answer(0)
    assert not g.answer(2)  # tether 3 is back: waited for again from now on ...
    assert g.active == {0, 1, 2}
    assert g.answer(1)  # ... so the step came with the last of the three
    g.close()
    assert not g.waiting and g.overdue(100.0) == set()
