"""The program's state machine (§6.4): states run tasks, monitor events switch states.

Each running state has a timeout [s]; when it expires the event ``timeout`` is raised, and a
state that does not say where ``timeout`` goes ends in the program's first failure state.
A controller ``fault`` that a state does not handle does the same.  A state entered more
often than its ``max_entries`` raises ``repeats`` at every step (after its monitors'
events: a round that has just reached its goal still ends in success), and ends in the
first failure state unless it says where ``repeats`` goes.
"""
from __future__ import annotations

from dataclasses import dataclass

from controller.language import Program


@dataclass(frozen=True)
class Transition:
    t: float  # [s] simulated time
    source: str
    target: str
    event: str

    def as_dict(self) -> dict:
        return {"t": round(self.t, 6), "from": self.source, "to": self.target, "event": self.event}


class StateMachine:
    def __init__(self, program: Program):
        self.program = program
        self.state = program.initial
        self.entered_at = 0.0
        self.transitions: list[Transition] = []
        self.entries: dict[str, int] = {self.state: 1}

    @property
    def finished(self) -> bool:
        return self.state in self.program.success or self.state in self.program.failure

    @property
    def succeeded(self) -> bool:
        return self.state in self.program.success

    @property
    def task(self) -> str | None:
        return None if self.finished else self.program.states[self.state].task

    def time_in_state(self, t: float) -> float:
        return t - self.entered_at

    def expire(self, t: float) -> Transition | None:
        """End the current state at time ``t`` as if its timeout had expired (the run's
        time budget is spent)."""
        if self.finished:
            return None
        return self._take(t, ["timeout"])

    def give_up(self, t: float, event: str) -> Transition | None:
        """End the program in its first failure state at time ``t`` (the run's time budget is
        spent: whatever the current state's transitions say, the run must end)."""
        if self.finished:
            return None
        tr = Transition(t, self.state, self.program.failure[0], event)
        self.transitions.append(tr)
        self.state = tr.target
        self.entered_at = t
        return tr

    def handle(self, t: float, events: list[str]) -> Transition | None:
        """Take the first event that the current state handles; raise the timeout if due."""
        if self.finished:
            return None
        state = self.program.states[self.state]
        events = list(events)
        if t - self.entered_at >= state.timeout:
            events.append("timeout")
        if state.max_entries is not None and self.entries.get(self.state, 0) > state.max_entries:
            events.append("repeats")
        return self._take(t, events)

    def _take(self, t: float, events: list[str]) -> Transition | None:
        state = self.program.states[self.state]
        for event in events:
            target = state.transitions.get(event)
            if target is None and event in ("timeout", "fault", "repeats"):
                target = self.program.failure[0]
            if target is not None:
                tr = Transition(t, self.state, target, event)
                self.transitions.append(tr)
                self.state = target
                self.entered_at = t
                self.entries[target] = self.entries.get(target, 0) + 1
                return tr
        return None
