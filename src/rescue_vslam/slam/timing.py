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


def limit_blas_threads(n: int = 1) -> int:
    """Ask an already loaded OpenBLAS for ``n`` threads (what threadpoolctl does). Our linear
    algebra is on small matrices, where OpenBLAS's thread hand-off costs more than it gives, and
    with tracking, feature extraction and mapping in parallel threads its threads fought them
    (a 6x6 solve took 0.5 ms instead of 0.01 ms). Returns how many libraries were told."""
    import ctypes
    import os
    told = 0
    try:
        with open("/proc/self/maps") as f:
            mapped = set(line.split()[-1] for line in f if "/" in line)
    except OSError:
        return 0
    # e.g. Debian's /usr/lib/x86_64-linux-gnu/openblas-pthread/libblas.so.3
    paths = sorted(p for p in mapped if "openblas" in p.lower() and ".so" in os.path.basename(p))
    for path in paths:
        try:
            lib = ctypes.CDLL(path)
        except OSError:
            continue
        for name in ("openblas_set_num_threads", "goto_set_num_threads"):
            fn = getattr(lib, name, None)
            if fn is not None:
                fn(int(n))
                told += 1
                break
    return told
