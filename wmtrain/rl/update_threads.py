"""How many torch CPU threads the PPO update takes.

While the networks learn the physics threads idle, so on a machine of its own the update is faster on every core
(2 cores, 256 environments: 1.59 → 0.87 s per update, docs/env.md "PPO"). On a machine shared with other work the
same parallel regions wait for a thread whose core is taken, and every core is slower than one (1.72 → 2.71 s with
one core busy). The arithmetic does not depend on the thread count, so the choice can be made by the clock:
:class:`ThreadChooser` times the update with one thread and with every core once every ``period`` updates and keeps
the faster until the next pair of probes, or until the kept one becomes ``slack`` times slower than the other was
(another job started: probe again at once).
"""

from __future__ import annotations

import os


class ThreadChooser:
    """Threads for each PPO update: ``fixed`` > 0 always; ``fixed = 0`` chooses between 1 and ``cores`` by the
    measured update time, re-measured every ``period`` updates (the load of a shared machine changes)."""

    def __init__(self, fixed: int = 0, cores: int | None = None, period: int = 50, slack: float = 1.5) -> None:
        if fixed < 0 or period < 2 or not slack > 1.0:
            raise ValueError(f"fixed must be >= 0, period >= 2 and slack > 1, got {fixed}, {period}, {slack}")
        self.slack = float(slack)
        self.fixed = int(fixed)
        self.cores = max(1, int(cores if cores is not None else (os.cpu_count() or 1)))
        self.period = int(period)
        self.count = 0  # updates so far
        self.chosen = self.cores
        self._probe_s: dict[int, float] = {}

    def candidates(self) -> tuple[int, ...]:
        return (1,) if self.cores == 1 else (1, self.cores)

    def threads(self) -> int:
        """Threads for the next update."""
        if self.fixed:
            return self.fixed
        cand = self.candidates()
        k = self.count % self.period
        return cand[k] if k < len(cand) else self.chosen

    def record(self, threads: int, seconds: float) -> None:
        """The update just run took ``seconds`` with ``threads``."""
        k = self.count % self.period
        self.count += 1
        if self.fixed:
            return
        cand = self.candidates()
        if k < len(cand):
            self._probe_s[threads] = float(seconds)
            if k == len(cand) - 1:
                self.chosen = min(cand, key=lambda n: self._probe_s.get(n, float("inf")))
            return
        others = [t for n, t in self._probe_s.items() if n != threads]
        if others and seconds > self.slack * min(others):
            self.count += -self.count % self.period  # the next update starts a new pair of probes
