"""The per-tick inputs of a node of the lockstep chain, paired by stamp (ROS-free).

A node of the chain (tracker, controller) acts on tick t once it holds every input it needs
for t: the plant's joint states and, on frame ticks, the frame's messages. :class:`TickBuffer`
keeps those inputs by kind and stamp, with the rules every such node shares:

- only *valid* inputs are stored (the node checks a message before :meth:`TickBuffer.put`), so
  a malformed or hostile message with a current stamp never stands in for the real one: the
  tick waits for a valid input (lockstep: the valid stream is unchanged by garbage);
- a stamp off the tick grid is refused (``OFF_GRID``);
- a stamp at or before the last processed tick is a re-send or arrived late (``OLD``);
- a second value for a kind and stamp is ignored, the first one counts (``DUPLICATE``);
- a stamp more than ``window_ticks`` past the last processed tick is refused (``TOO_FAR``;
  before the first tick, more than ``window_ticks`` stamps of one kind): no input from the
  future can fill the buffer, so memory is bounded by ``len(kinds) * window_ticks`` values.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field
from typing import Any

from needle_plant.ticks import TickError, tick_index

__all__ = ['DUPLICATE', 'OFF_GRID', 'OLD', 'STORED', 'TOO_FAR', 'LoopOutput', 'TickBuffer']

STORED = 'stored'
OLD = 'old'
DUPLICATE = 'duplicate'
OFF_GRID = 'off_grid'
TOO_FAR = 'too_far'


@dataclass
class LoopOutput:
    """What one input to a node's ROS-free loop led to, besides the loop's own results.

    Attributes:
        refused: (topic or input, why) of the inputs refused (the node counts and warns).
        resend: the input was the plant re-sending the last computed tick (the node publishes
            its last output again).
    """

    refused: list[tuple[str, str]] = field(default_factory=list)
    resend: bool = False


class TickBuffer:
    """Inputs by kind and stamp until their tick is processed.

    Args:
        dt_ns: the control period [ns] (the grid every stamp must lie on).
        kinds: names of the inputs (e.g. ``('joints', 'image', 'probe')``).
        window_ticks: how far past the last processed tick a stamp may be [ticks], >= 1.
    """

    def __init__(self, dt_ns: int, kinds: Iterable[str], *, window_ticks: int = 200) -> None:
        if dt_ns <= 0:
            raise TickError(f'dt_ns must be > 0, got {dt_ns}')
        if window_ticks < 1:
            raise TickError(f'window_ticks must be >= 1, got {window_ticks}')
        self.dt_ns = int(dt_ns)
        self.window_ticks = int(window_ticks)
        self._values: dict[str, dict[int, Any]] = {k: {} for k in kinds}
        self.last_ns: int | None = None  # the last processed tick

    def check(self, t_ns: int) -> str | None:
        """Why a stamp cannot be stored (OFF_GRID / OLD / TOO_FAR), or None when it can."""
        try:
            tick_index(t_ns, self.dt_ns)
        except TickError:
            return OFF_GRID
        if self.last_ns is not None:
            if t_ns <= self.last_ns:
                return OLD
            if t_ns > self.last_ns + self.window_ticks * self.dt_ns:
                return TOO_FAR
        return None

    def put(self, kind: str, t_ns: int, value: Any) -> str:
        """Store a valid input; returns STORED or why it was not stored."""
        why = self.check(t_ns)
        if why is not None:
            return why
        slot = self._values[kind]
        if t_ns in slot:
            return DUPLICATE
        if self.last_ns is None and len(slot) >= self.window_ticks:
            return TOO_FAR  # before the first tick: at most a window of stamps per kind
        slot[t_ns] = value
        return STORED

    def store(self, kind: str, t_ns: int, value: Any, out: LoopOutput, label: str) -> bool:
        """:meth:`put`; a stamp off the grid or too far ahead is refused into ``out.refused`` as
        (`label`, why) naming the stamp, the grid and the last tick. True when stored (an old
        or duplicate stamp is dropped silently: a re-send, or a late copy)."""
        outcome = self.put(kind, t_ns, value)
        if outcome in (OFF_GRID, TOO_FAR):
            out.refused.append(
                (
                    label,
                    f'stamp {t_ns} ns is {outcome.replace("_", " ")} (tick grid {self.dt_ns} ns, '
                    f'last tick {self.last_ns})',
                )
            )
        return outcome == STORED

    def has(self, kind: str, t_ns: int) -> bool:
        """True when an input of `kind` for `t_ns` is held."""
        return t_ns in self._values[kind]

    def get(self, kind: str, t_ns: int, default: Any = None) -> Any:
        """The input of `kind` for `t_ns` (or `default`)."""
        return self._values[kind].get(t_ns, default)

    def stamps(self, kind: str) -> list[int]:
        """Held stamps of `kind`, oldest first."""
        return sorted(self._values[kind])

    def common(self, *kinds: str) -> list[int]:
        """Stamps held for every one of `kinds`, oldest first."""
        sets = [set(self._values[k]) for k in kinds]
        return sorted(set.intersection(*sets)) if sets else []

    def done(self, t_ns: int) -> None:
        """Tick `t_ns` is processed: forget every input at or before it."""
        self.last_ns = t_ns if self.last_ns is None else max(self.last_ns, t_ns)
        for slot in self._values.values():
            for t in [t for t in slot if t <= self.last_ns]:
                del slot[t]

    def __len__(self) -> int:
        return sum(len(slot) for slot in self._values.values())
