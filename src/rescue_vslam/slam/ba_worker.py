"""Bundle adjustment in a worker process, so GTSAM's optimiser (which holds the GIL) runs on
another core while tracking goes on. The worker is ``python -m rescue_vslam.slam.ba_server``
talking pickled arrays over its stdin/stdout: independent of the caller's ``__main__``
(unlike multiprocessing's spawn)."""

import os
import pickle
import struct
import subprocess
import sys
import threading
from typing import Any


def _read_exact(stream, n: int) -> bytes:
    buf = b""
    while len(buf) < n:
        chunk = stream.read(n - len(buf))
        if not chunk:
            raise EOFError("bundle-adjustment worker closed its pipe")
        buf += chunk
    return buf


def _send(stream, obj: Any) -> None:
    data = pickle.dumps(obj, protocol=pickle.HIGHEST_PROTOCOL)
    stream.write(struct.pack("<Q", len(data)))
    stream.write(data)
    stream.flush()


def _recv(stream) -> Any:
    (n,) = struct.unpack("<Q", _read_exact(stream, 8))
    return pickle.loads(_read_exact(stream, n))


class BaWorker:
    """``worker(*args)`` runs :func:`bundle_adjustment.local_ba_problem` in the worker."""

    def __init__(self) -> None:
        env = dict(os.environ)
        pkg_root = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
        env["PYTHONPATH"] = pkg_root + os.pathsep + env.get("PYTHONPATH", "")
        env.setdefault("OMP_NUM_THREADS", "1")
        self.proc = subprocess.Popen([sys.executable, "-m", "rescue_vslam.slam.ba_server"],
                                     stdin=subprocess.PIPE, stdout=subprocess.PIPE, env=env)
        self._lock = threading.Lock()
        self.call("ping")

    def call(self, name: str, *args: Any) -> Any:
        with self._lock:
            _send(self.proc.stdin, (name, args))
            ok, result = _recv(self.proc.stdout)
        if not ok:
            raise RuntimeError("bundle-adjustment worker failed: %s" % result)
        return result

    def __call__(self, *args: Any) -> Any:
        return self.call("local_ba", *args)

    def close(self) -> None:
        if self.proc.poll() is None:
            try:
                _send(self.proc.stdin, ("quit", ()))
                self.proc.stdin.close()
                self.proc.wait(timeout=5)
            except (OSError, subprocess.TimeoutExpired, ValueError):
                self.proc.kill()
                self.proc.wait()
