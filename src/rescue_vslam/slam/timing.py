"""Wall-clock time per pipeline stage (thread-safe enough for two threads)."""

import contextlib
import threading
import time
from typing import Dict, Iterator


class StageTimers:
    def __init__(self) -> None:
        self.total = {}  # type: Dict[str, float]
        self.count = {}  # type: Dict[str, int]
        self._lock = threading.Lock()
        self._local = threading.local()

    @contextlib.contextmanager
    def time(self, name: str) -> Iterator[None]:
        stack = getattr(self._local, "stack", None)
        if stack is None:
            stack = self._local.stack = []
        if name in stack:  # nested use of the same stage counts once
            yield
            return
        stack.append(name)
        t0 = time.perf_counter()
        try:
            yield
        finally:
            dt = time.perf_counter() - t0
            stack.pop()
            with self._lock:
                self.total[name] = self.total.get(name, 0.0) + dt
                self.count[name] = self.count.get(name, 0) + 1

    def as_dict(self) -> Dict[str, Dict[str, float]]:
        with self._lock:
            return {k: {"total_s": round(v, 4), "calls": self.count[k]}
                    for k, v in sorted(self.total.items())}
