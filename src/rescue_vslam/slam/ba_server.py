"""Entry of the bundle-adjustment worker process (``python -m rescue_vslam.slam.ba_server``);
kept out of the package's imports so runpy runs it cleanly."""

import signal
import sys

from rescue_vslam.slam.ba_worker import _recv, _send


def _serve() -> int:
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
            if name == "ping":
                result = "pong"
            elif name == "local_ba":
                result = local_ba_problem(*args)
            else:
                raise ValueError("unknown request %r" % name)
            _send(stdout, (True, result))
        except Exception as exc:  # reported to the caller
            _send(stdout, (False, "%s: %s" % (type(exc).__name__, exc)))


if __name__ == "__main__":
    sys.exit(_serve())
