"""rclpy.callback_groups: which callbacks an executor may run concurrently."""

from __future__ import annotations

import threading
import weakref
from typing import Any

__all__ = ['CallbackGroup', 'MutuallyExclusiveCallbackGroup', 'ReentrantCallbackGroup']


class CallbackGroup:
    """Base class: a set of entities with a concurrency rule."""

    def __init__(self) -> None:
        self.entities: weakref.WeakSet = weakref.WeakSet()
        self._lock = threading.Lock()

    def add_entity(self, entity: Any) -> None:
        """Add a subscription, timer, client, service or waitable to the group."""
        self.entities.add(entity)

    def has_entity(self, entity: Any) -> bool:
        """True if `entity` belongs to this group."""
        return entity in self.entities

    def can_execute(self, entity: Any) -> bool:
        """True if `entity`'s callback may start now."""
        raise NotImplementedError

    def beginning_execution(self, entity: Any) -> bool:
        """Claim the right to run `entity`'s callback; False if it may not run now."""
        raise NotImplementedError

    def ending_execution(self, entity: Any) -> None:
        """Release the claim taken by beginning_execution."""
        raise NotImplementedError


class ReentrantCallbackGroup(CallbackGroup):
    """Callbacks may run in parallel with each other and themselves."""

    def can_execute(self, entity: Any) -> bool:
        """Always True."""
        return True

    def beginning_execution(self, entity: Any) -> bool:
        """Always True."""
        return True

    def ending_execution(self, entity: Any) -> None:
        """Nothing to release."""


class MutuallyExclusiveCallbackGroup(CallbackGroup):
    """At most one callback of the group runs at a time (the default group of a node)."""

    def __init__(self) -> None:
        super().__init__()
        self._active_entity: Any = None

    def can_execute(self, entity: Any) -> bool:
        """True when no callback of the group is running."""
        with self._lock:
            return self._active_entity is None

    def beginning_execution(self, entity: Any) -> bool:
        """Claim the group for `entity`."""
        with self._lock:
            if self._active_entity is None:
                self._active_entity = entity
                return True
            return False

    def ending_execution(self, entity: Any) -> None:
        """Release the group."""
        with self._lock:
            if self._active_entity is entity:
                self._active_entity = None
