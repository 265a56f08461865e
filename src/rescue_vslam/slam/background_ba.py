"""Local bundle adjustment in the background (``threaded: true``; docs/slam.md, Threading
model), all of it here:

- :class:`BaWorker`, the worker process: ``python -m rescue_vslam.slam.ba_server`` running
  :func:`serve`, talking pickled arrays over its stdin/stdout (independent of the caller's
  ``__main__``, unlike multiprocessing's spawn). GTSAM holds the GIL while it optimises, so in
  a thread it would stall tracking; in a process it runs on the other core.
- :class:`BaJob`, one BA problem copied out of the map (``LocalMapper.prepare_ba``).
- :class:`BackgroundBa`, the pipeline: the BA of keyframe n is solved in the worker from a
  thread of its own while tracking goes on, and goes into the map at a fixed frame, n's frame
  + 1 + ``ba_apply_delay_frames``, or when keyframe n+1 is mapped if that comes first
  (waiting there if it is not done yet). Results land at fixed points of the sequence, so a
  run does not depend on thread timing. It owns the worker, which also runs the final global
  BA (:meth:`BackgroundBa.run`) after the pipeline has stopped.

Recovery: a job that fails (the solver raised, or the worker process died: killed, out of
memory) is dropped, its keyframe simply not optimised that round, and the map goes on; a dead
worker is started again before the next job. The first failure is reported in one line
(``report``), later ones only counted (:attr:`BackgroundBa.failures`), so a worker that keeps
failing does not flood the log, and a blocking :meth:`BackgroundBa.run` (the final global BA)
is tried once more on a new worker before its error goes up.
"""

import contextlib
import os
import pickle
import signal
import struct
import subprocess
import sys
import threading
from concurrent.futures import ThreadPoolExecutor
from typing import Any, Callable, List, Optional, Tuple


# ---- the worker process ----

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


class WorkerDied(RuntimeError):
    """The worker process is gone (its pipe closed): it must be started again."""


class BaWorker:
    """``worker(*args)`` runs :func:`bundle_adjustment.local_ba_problem` in the worker
    process (started here, ~0.6 s; a ROS node starts it before the first image comes). A
    request to a dead worker raises :class:`WorkerDied`; :meth:`restart` starts a new one."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self.proc = None  # type: Optional[subprocess.Popen]
        self.starts = 0
        self._start()

    def _start(self) -> None:
        env = dict(os.environ)
        pkg_root = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
        env["PYTHONPATH"] = pkg_root + os.pathsep + env.get("PYTHONPATH", "")
        env.setdefault("OMP_NUM_THREADS", "1")
        self.proc = subprocess.Popen([sys.executable, "-m", "rescue_vslam.slam.ba_server"],
                                     stdin=subprocess.PIPE, stdout=subprocess.PIPE, env=env)
        self.starts += 1
        self.call("ping")

    def alive(self) -> bool:
        return self.proc is not None and self.proc.poll() is None

    def call(self, name: str, *args: Any) -> Any:
        with self._lock:
            try:
                _send(self.proc.stdin, (name, args))
                ok, result = _recv(self.proc.stdout)
            except (EOFError, OSError, ValueError) as exc:  # pipe closed: the process is gone
                raise WorkerDied("bundle-adjustment worker died (%s)"
                                 % (self._exit_text() or exc))
        if not ok:
            raise RuntimeError("bundle-adjustment worker failed: %s" % result)
        return result

    def _exit_text(self) -> str:
        try:
            code = self.proc.wait(timeout=1.0)
        except subprocess.TimeoutExpired:
            return ""
        return "killed by signal %d" % -code if code < 0 else "exit status %d" % code

    def restart(self) -> None:
        """A new worker process in place of this one (dead or not)."""
        with self._lock:
            self._stop()
        self._start()

    def __call__(self, *args: Any) -> Any:
        return self.call("local_ba", *args)

    def _stop(self) -> None:
        proc = self.proc
        if proc is None:
            return
        if proc.poll() is None:
            try:
                _send(proc.stdin, ("quit", ()))
                proc.stdin.close()
                proc.wait(timeout=5)
            except (OSError, subprocess.TimeoutExpired, ValueError):
                proc.kill()
                proc.wait()
        for stream in (proc.stdin, proc.stdout):
            try:
                stream.close()
            except (OSError, ValueError):
                pass

    def close(self) -> None:
        self._stop()


def serve() -> int:
    """The worker's loop (``python -m rescue_vslam.slam.ba_server``): requests from stdin,
    results to stdout, until EOF or "quit"."""
    # Ctrl-C / roslaunch's SIGINT goes to the whole process group: the parent decides when the
    # worker stops (EOF or "quit"), so the worker ignores it instead of dying mid-request.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    from rescue_vslam.slam.bundle_adjustment import local_ba_problem
    import gtsam  # noqa: F401  (loaded before the first request)
    stdin, stdout = sys.stdin.buffer, sys.stdout.buffer
    while True:
        try:
            name, args = _recv(stdin)
        except EOFError:
            return 0
        if name == "quit":
            return 0
        try:
            try:
                if name == "ping":
                    result = "pong"
                elif name == "local_ba":
                    result = local_ba_problem(*args)
                else:
                    raise ValueError("unknown request %r" % name)
                reply = (True, result)
            except Exception as exc:  # reported to the caller
                reply = (False, "%s: %s" % (type(exc).__name__, exc))
            _send(stdout, reply)
        except (BrokenPipeError, ValueError, OSError):
            return 0  # the caller is gone (it stopped, or was killed): nothing to answer


# ---- the pipeline ----

class BaJob:
    """One BA problem copied out of the map, and what is needed to put its result back."""

    def __init__(self, kfs, pts, obs_idx, args, version) -> None:
        self.kfs, self.pts, self.obs_idx = kfs, pts, obs_idx
        self.args, self.version = args, version  # args: local_ba_problem's, fixed flags included


Apply = Callable[[BaJob, Any], None]  # puts a job's result into the map (LocalMapper.apply_ba)


class BackgroundBa:
    """Local BA pipelined with mapping, one job at a time (see the module's docstring).

    ``worker``: the process that solves the jobs (:meth:`start`) and the blocking calls
    (:meth:`run`); None for one driven only through :meth:`submit` with a solver of its own.
    ``timers``: a ``StageTimers`` for "local_ba" (the solve) and "wait_for_ba" (waiting for
    a result to apply). ``report``: called with one line at the first failed job (default:
    stderr); see the module's doc, Recovery."""

    def __init__(self, worker: Optional[BaWorker] = None, delay_frames: int = 1,
                 timers=None, report: Optional[Callable[[str], None]] = None) -> None:
        self.worker = worker
        self.delay_frames = int(delay_frames)
        self.timers = timers
        self.report = report or _to_stderr
        self.failures = 0          # jobs dropped because they failed
        self.restarts = 0          # worker processes started again
        self.errors = []  # type: List[str]  # the failures' messages, the latest few
        self._pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="local-ba")
        self._pending = None  # type: Optional[Tuple[BaJob, Any]]
        self.due_frame = -1
        self.running = True

    @classmethod
    def for_system(cls, params, worker: Optional[BaWorker], timers) -> Optional["BackgroundBa"]:
        """A threaded system's background BA, with ``worker`` (one started already) or a new
        one; None with ``threaded: false``, where a ``worker`` given is closed at once (not
        needed)."""
        if not params.threaded:
            if worker is not None:
                worker.close()
            return None
        return cls(worker if worker is not None else BaWorker(), params.ba_apply_delay_frames,
                   timers)

    def _time(self, name: str):
        return self.timers.time(name) if self.timers is not None else contextlib.nullcontext()

    # ---- solving ----
    def run(self, *args: Any) -> Any:
        """``local_ba_problem(*args)`` in the worker, in the caller's thread (blocking); a
        worker found dead is started again and the problem tried once more."""
        if self.worker is None:
            raise RuntimeError("this background BA has no worker process")
        self._revive()
        try:
            return self.worker(*args)
        except WorkerDied as exc:
            self._failed(exc, "tried again on a new worker")
            self._revive()
            return self.worker(*args)

    def _revive(self) -> None:
        """A dead worker process started again (before a job is sent to it)."""
        worker = self.worker
        if worker is not None and hasattr(worker, "alive") and not worker.alive():
            worker.restart()
            self.restarts += 1

    def _failed(self, exc: BaseException, what: str) -> None:
        self.failures += 1
        self.errors = (self.errors + ["%s: %s" % (type(exc).__name__, exc)])[-5:]
        if self.failures == 1:
            self.report("local bundle adjustment failed (%s: %s); %s, the map goes on "
                        "(later failures are counted, not logged)"
                        % (type(exc).__name__, exc, what))

    def _solve(self, job: BaJob) -> Any:
        with self._time("local_ba"):
            return self.run(*job.args)

    # ---- the pipeline ----
    def start(self, job: BaJob, frame_index: int) -> None:
        """Solve the BA of the keyframe made at ``frame_index`` in the worker; its result is
        due at frame ``frame_index + 1 + delay_frames``."""
        self.submit(job, self._solve, frame_index + 1 + self.delay_frames)

    def submit(self, job: Any, solve: Callable, due_frame: int = -1) -> None:
        """``solve(job)`` on the pipeline's thread, due at ``due_frame``."""
        if not self.running:
            raise RuntimeError("the background BA has stopped")
        if self._pending is not None:
            raise RuntimeError("a local BA is already pending")
        try:
            self._revive()
        except Exception as exc:  # (no new process: this job fails, the next one tries again)
            self._pending = (job, _failed_future(exc))
            self.due_frame = due_frame
            return
        self._pending = (job, self._pool.submit(solve, job))
        self.due_frame = due_frame

    def due(self, frame_index: int) -> bool:
        return self._pending is not None and frame_index >= self.due_frame

    def idle(self) -> bool:
        return self._pending is None or self._pending[1].done()

    def collect(self) -> Optional[tuple]:
        """(job, result) of the pending BA once it is done, or None: none pending, or it
        failed (then it is dropped, reported once and counted; a dead worker is started again
        for the next job)."""
        if self._pending is None:
            return None
        job, future = self._pending
        self._pending = None
        try:
            return job, future.result()
        except Exception as exc:
            self._failed(exc, "its keyframe is not optimised this round"
                         + (" and the worker is started again" if isinstance(exc, WorkerDied)
                            else ""))
            return None

    def finish(self, apply: Apply) -> None:
        """Wait for the pending BA, if any, and ``apply(job, result)``."""
        with self._time("wait_for_ba"):
            done = self.collect()
        if done is not None:
            apply(*done)

    def apply_if_due(self, frame_index: int, apply: Apply) -> None:
        """Before tracking frame ``frame_index``: the pending BA into the map if it is due
        (waiting for it if need be)."""
        if self.due(frame_index):
            self.finish(apply)

    def discard(self) -> None:
        """Wait for the pending BA and drop its result (the map it was for is gone)."""
        self.collect()

    def stop(self, apply: Optional[Apply] = None) -> None:
        """End the pipeline: the pending BA applied with ``apply`` (dropped without, or when
        it failed), its thread stopped. The worker stays, for :meth:`run`, until
        :meth:`close`. An error of ``apply`` is raised after the thread has stopped."""
        try:
            if apply is not None and self.running:
                self.finish(apply)
        finally:
            self.running = False
            self._pending = None
            self._pool.shutdown(wait=True)

    def close(self) -> None:
        """Stop everything, the worker process too; never raises. A job still being solved
        is not waited for: the worker is stopped under it (its thread then ends at once)."""
        self.running = False
        self._pending = None
        worker, self.worker = self.worker, None
        if worker is not None:
            try:
                worker.close()
            except Exception:  # (never raises)
                pass
        self._pool.shutdown(wait=True)


def _to_stderr(message: str) -> None:
    sys.stderr.write("rescue_vslam: %s\n" % message)
    sys.stderr.flush()


def _failed_future(exc: BaseException):
    from concurrent.futures import Future
    future = Future()  # type: Future
    future.set_exception(exc)
    return future
