"""When the simulator computes a control period: the real-time pacing and the lockstep gate.

ROS-free, so that the clock logic is unit-tested apart from the node, and the node only calls
it from its timers and subscriptions.

- ``RealtimePacer``: period k is due at wall time wall0 + k T / rtf. A tick computes every due
  period, but at most ``max_catchup``; periods beyond that are given up (the simulated clock
  slips behind the wall clock) instead of the catch-up growing without bound and starving the
  command subscriptions. A tick that finds more than one period due counts deadline misses.
- ``LockstepGate``: after publishing period k the simulator waits for one command from every
  active controller; a controller silent for ``timeout`` wall seconds is dropped from the wait
  (its winch then holds) and is waited for again once it answers.
"""

from __future__ import annotations

from dataclasses import dataclass, field


@dataclass
class RealtimePacer:
    period: float  # [s] simulated control period
    real_time_factor: float  # simulated seconds per wall second
    max_catchup: int  # most periods computed in one tick
    wall0: float | None = None  # wall time of period 0
    deadline_misses: int = 0
    slipped: int = 0  # periods given up

    def start(self, now: float) -> None:
        self.wall0 = now

    def due(self, now: float, k: int) -> int:
        """How many periods to compute now, with ``k`` computed so far (at least one)."""
        target = int((now - self.wall0) * self.real_time_factor / self.period) - self.slipped
        behind = target - k
        if behind > 1:
            self.deadline_misses += behind - 1
        if behind > self.max_catchup:
            self.slipped += behind - self.max_catchup
            behind = self.max_catchup
        return max(1, behind)


@dataclass
class LockstepGate:
    n: int  # controllers
    timeout: float  # [s wall] silence before a controller is dropped from the wait
    active: set = field(default_factory=set)  # controllers waited for
    pending: set = field(default_factory=set)  # those that answered this period
    wait_start: float | None = None  # wall time the current wait began; None: not waiting

    def __post_init__(self):
        self.active = set(range(self.n))

    @property
    def waiting(self) -> bool:
        return self.wait_start is not None

    def open(self, now: float) -> None:
        """Period published: wait for the answers."""
        self.pending = set()
        self.wait_start = now

    def close(self) -> None:
        self.pending = set()
        self.wait_start = None

    def answer(self, i: int) -> bool:
        """Controller i answered; True when every active controller has (step now)."""
        if not self.waiting:
            return False
        self.pending.add(i)
        self.active.add(i)
        return self.active <= self.pending

    def overdue(self, now: float) -> set:
        """The controllers dropped now for silence (empty while within the timeout)."""
        if not self.waiting or now - self.wait_start <= self.timeout:
            return set()
        missing = self.active - self.pending
        self.active -= missing
        return missing
