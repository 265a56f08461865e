"""Node scaffolding: a node's main run so that bad input (a parameter, a file, a model) is one
ROS fatal error naming what is at fault, and the node exits with status 2."""

import sys
import threading
import time
from typing import Callable

import rospy

from rescue_vslam.errors import InputError

EXIT_BAD_INPUT = 2

_FATAL = []


def _log_fatal_to_rosout(message: str, timeout: float = 5.0) -> None:
    """logfatal once /rosout has a subscriber (its publisher is latched, but any later message,
    e.g. a TCP warning, would replace ours), then a moment for it to go out."""
    try:
        from rospy.impl import rosout
        pub = rosout._rosout_pub
        deadline = time.time() + timeout
        while pub is not None and pub.get_num_connections() == 0 and time.time() < deadline:
            time.sleep(0.05)
    except Exception:  # best effort: stderr has the message anyway
        pass
    rospy.logfatal(message)
    time.sleep(0.3)


def fatal(message: str) -> None:
    """From a callback: log a ROS fatal error and shut the node down; it exits with status 2
    (``run_node``'s main thread exits once rospy.spin returns).

    The shutdown runs in a thread of its own: rospy runs the on_shutdown hooks in the thread
    that signals, and a hook that takes a lock the calling callback holds (a node's close())
    would otherwise wait for ever: the node then neither exited nor stopped on SIGINT."""
    rospy.logfatal(message)
    _FATAL.append(message)
    threading.Thread(target=rospy.signal_shutdown, args=(message,), name="fatal-shutdown",
                     daemon=True).start()


def run_node(main: Callable[[], None]) -> None:
    """Run a node's main; an InputError (bad parameter, file, model) is logged as a ROS fatal
    error naming what is at fault (stderr and /rosout), and the node exits with status 2 (also
    after ``fatal`` from a callback)."""
    try:
        main()
        if _FATAL:
            sys.exit(EXIT_BAD_INPUT)
    except InputError as exc:
        message = str(exc)
        if rospy.core.is_initialized():
            _log_fatal_to_rosout(message)
            rospy.signal_shutdown(message)
        else:
            sys.stderr.write("error: %s\n" % message)
            sys.stderr.flush()
        sys.exit(EXIT_BAD_INPUT)
    except rospy.ROSInterruptException:
        pass

