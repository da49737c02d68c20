"""Plants kept open between the runs of one process (a sweep worker).

Inside ``with reusing_plants(pool):`` a run hands its plant back to the pool instead of
freeing it; the pool terminates and resets it (``fmi2Reset`` / ``fmi3Reset``: the state right
after instantiation), and the next run of the same FMU file takes it instead of extracting,
loading and instantiating the FMU again. A plant without ``reset`` (a system of FMUs), or one
whose reset fails, is freed and the next run opens a fresh one. Outside such a block nothing
changes: every run opens and frees its own plant.
"""

from __future__ import annotations

import contextlib
import threading
from collections.abc import Callable, Iterator
from contextvars import ContextVar
from pathlib import Path

from hil.errors import HilError

PoolKey = tuple[str, int, int, str]


def pool_key(fmu: str | Path, instance_name: str) -> PoolKey:
    """What makes two opened plants interchangeable: the same file (path, size, mtime) and
    instance name."""
    path = Path(fmu).resolve()
    st = path.stat()
    return (str(path), st.st_mtime_ns, st.st_size, instance_name)


class PlantPool:
    """Idle plants by :func:`pool_key`, and how many were opened and reused (counts)."""

    def __init__(self) -> None:
        self._idle: dict[PoolKey, list[object]] = {}
        self._lock = threading.Lock()
        self.opened = 0
        self.reused = 0
        self.discarded = 0

    def take(self, key: PoolKey, open_new: Callable[[], object]) -> object:
        """An idle plant of ``key`` (already reset), else ``open_new()``."""
        with self._lock:
            idle = self._idle.get(key)
            if idle:
                self.reused += 1
                return idle.pop()
            self.opened += 1
        return open_new()

    def give_back(self, key: PoolKey, plant: object) -> None:
        """Terminate and reset ``plant`` for the next run of ``key``; free it when it cannot be
        reset."""
        reset = getattr(plant, "reset", None)
        try:
            if reset is None:
                raise HilError("this kind of plant cannot be reset")
            reset()
        except HilError:
            self.discard(plant)
            return
        with self._lock:
            self._idle.setdefault(key, []).append(plant)

    def discard(self, plant: object) -> None:
        """Free ``plant`` (a failed run, or one that cannot be reset)."""
        self.discarded += 1
        with contextlib.suppress(Exception):
            plant.close()

    def counts(self) -> dict[str, int]:
        """Plants opened, reused and discarded so far."""
        return {"opened": self.opened, "reused": self.reused, "discarded": self.discarded}

    def close(self) -> None:
        """Free every idle plant."""
        with self._lock:
            plants = [p for idle in self._idle.values() for p in idle]
            self._idle.clear()
        for plant in plants:
            with contextlib.suppress(Exception):
                plant.close()


_ACTIVE: ContextVar[PlantPool | None] = ContextVar("hil_plant_pool", default=None)


def active_pool() -> PlantPool | None:
    """The pool the runs of this context hand their plants back to (None: no reuse)."""
    return _ACTIVE.get()


@contextlib.contextmanager
def reusing_plants(pool: PlantPool) -> Iterator[PlantPool]:
    """Runs inside this block take and give back their plants through ``pool``."""
    token = _ACTIVE.set(pool)
    try:
        yield pool
    finally:
        _ACTIVE.reset(token)
