"""Stopping a CLI run cleanly: SIGINT (Ctrl-C), SIGTERM (kill, systemd, roslaunch) and SIGHUP
(a closed terminal or ssh session) are handled alike.

``install()`` (the CLI's main does it) sets the handlers. Inside ``graceful()`` (a run's frame
loop) the first signal only asks the loop to stop: the loop checks ``requested()`` before each
frame, ends, and the run writes what it did (the CSV up to its last frame, the video finished,
SLAM's and the mission's files). Outside it (loading a model, the final writes), or at a second
signal, :class:`Interrupted` is raised at once; files are written atomically, so nothing is left
half-written either way. The exit status is 128 + the signal's number: 130, 143, 129.
"""

import signal
import threading
from contextlib import contextmanager
from typing import Iterator, Optional

SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)

_state = {"signum": None, "armed": 0}


class Interrupted(KeyboardInterrupt):
    """A stop signal that arrived where the run could not stop by itself."""

    def __init__(self, signum: int) -> None:
        super(Interrupted, self).__init__(signal_name(signum))
        self.signum = signum

    @property
    def exit_status(self) -> int:
        return exit_status(self.signum)


def signal_name(signum: int) -> str:
    try:
        return signal.Signals(signum).name
    except ValueError:
        return "signal %d" % signum


def exit_status(signum: int) -> int:
    return 128 + int(signum)


def _handler(signum, _frame) -> None:
    if _state["armed"] and _state["signum"] is None:
        _state["signum"] = signum
        return
    raise Interrupted(signum)


def install() -> bool:
    """The handlers for SIGINT, SIGTERM and SIGHUP (main thread only; False elsewhere)."""
    if threading.current_thread() is not threading.main_thread():
        return False
    _state["signum"] = None
    for signum in SIGNALS:
        signal.signal(signum, _handler)
    return True


def requested() -> Optional[int]:
    """The signal that asked the run to stop (None: none did)."""
    return _state["signum"]


@contextmanager
def graceful() -> Iterator[None]:
    """A stretch (a frame loop) that checks ``requested()`` and stops by itself."""
    _state["armed"] += 1
    try:
        yield
    finally:
        _state["armed"] -= 1
