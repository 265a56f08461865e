"""What the nodes report on ``/diagnostics`` (diagnostic_updater), decided without ROS: each
check is a small class or function that returns a :class:`Status` (level, one-line message,
key/value pairs); :func:`attach` hands it to a ``diagnostic_updater.Updater``.

Levels are diagnostic_msgs/DiagnosticStatus's: OK 0, WARN 1, ERROR 2.

- SLAM state (slam_node): OK while tracking, WARN while initialising or lost for less than
  ``lost_error_s``, ERROR when lost longer (or no image has come at all for that long).
- Dropped frames (slam_node, recorder_node): images that never reached the work (the
  subscriber keeps the latest only, or the writer's queue was full), counted from the
  headers' ``seq`` gaps or by the node; WARN when more than half of the images since the last
  report were dropped.
- Detector latency (detector_node): mean and max of the detector's time per frame over the
  last frames; WARN above ``latency_warn_ms``.
- Free disk (recorder_node): WARN below ``min_free_mb`` in the run's folder, ERROR when a
  write failed.
"""

import collections
import shutil
from typing import Callable, List, Optional, Tuple

OK, WARN, ERROR = 0, 1, 2
HARDWARE_ID = "rescue_vslam"


class Status(object):
    def __init__(self, level: int, message: str, values: Optional[List[Tuple[str, str]]] = None):
        self.level = level
        self.message = message
        self.values = list(values or [])

    def __repr__(self) -> str:
        return "Status(%d, %r, %r)" % (self.level, self.message, self.values)


def slam_state(state: Optional[str], lost_for_s: Optional[float], lost_error_s: float) -> Status:
    """``state`` the latest SlamStatus state (None: no image yet); ``lost_for_s`` seconds since
    the last tracked frame (or since the node started while nothing was tracked)."""
    values = [("state", state or "none"),
              ("seconds since tracked", "%.1f" % lost_for_s if lost_for_s is not None else "-")]
    if state == "TRACKING":
        return Status(OK, "tracking", values)
    long_lost = lost_for_s is not None and lost_for_s >= lost_error_s
    if state is None:
        return Status(ERROR if long_lost else WARN, "no images yet", values)
    if state == "LOST":
        return Status(ERROR if long_lost else WARN, "lost for %.1f s" % (lost_for_s or 0.0),
                      values)
    return Status(ERROR if long_lost else WARN, state.lower(), values)


class DropCounter(object):
    """Images dropped before the work, from the ``seq`` of the images that got through (a
    publisher numbers its messages 1, 2, 3 ...; a gap is images dropped), or from
    :meth:`dropped` where the node drops them itself."""

    def __init__(self) -> None:
        self.last_seq = None       # type: Optional[int]
        self.total_seen = 0
        self.total_dropped = 0
        self._seen = 0             # since the last report
        self._dropped = 0

    def note(self, seq: int) -> None:
        """An image that got through, with its header's seq."""
        seq = int(seq)
        if self.last_seq is not None and seq > self.last_seq + 1:
            self.dropped(seq - self.last_seq - 1)
        # (seq going back: a new publisher, a restarted bag: counting starts again there)
        self.last_seq = seq
        self.total_seen += 1
        self._seen += 1

    def dropped(self, n: int = 1) -> None:
        self.total_dropped += n
        self._dropped += n

    def status(self) -> Status:
        seen, dropped = self._seen, self._dropped
        self._seen = self._dropped = 0
        values = [("dropped", str(self.total_dropped)), ("processed", str(self.total_seen)),
                  ("dropped since last report", str(dropped)),
                  ("processed since last report", str(seen))]
        if dropped > seen:
            return Status(WARN, "%d of %d images dropped" % (dropped, dropped + seen), values)
        return Status(OK, "%d dropped in all" % self.total_dropped, values)


class LatencyWindow(object):
    """The latest ``size`` latencies (ms)."""

    def __init__(self, warn_ms: float, size: int = 30) -> None:
        self.warn_ms = warn_ms
        self.times = collections.deque(maxlen=size)   # the latest latencies (ms)
        self.count = 0

    def add(self, ms: float) -> None:
        self.times.append(float(ms))
        self.count += 1

    def status(self) -> Status:
        if not self.times:
            return Status(WARN, "no frames yet", [("frames", "0")])
        mean = sum(self.times) / len(self.times)
        worst = max(self.times)
        values = [("mean ms", "%.1f" % mean), ("max ms", "%.1f" % worst),
                  ("frames", str(self.count)), ("warn above ms", "%g" % self.warn_ms)]
        if mean > self.warn_ms:
            return Status(WARN, "slow: %.0f ms per frame" % mean, values)
        return Status(OK, "%.0f ms per frame" % mean, values)


def free_disk(path: str, min_free_mb: float, write_error: Optional[str] = None,
              usage: Callable[[str], Tuple[int, int, int]] = shutil.disk_usage) -> Status:
    """The free space where ``path`` lies (``usage``: shutil.disk_usage, or another for
    tests)."""
    try:
        total, _, free = usage(path)
    except OSError as exc:
        return Status(ERROR, "cannot read the free space of %s: %s" % (path, exc.strerror),
                      [("folder", path)])
    free_mb = free / 1e6
    values = [("folder", path), ("free MB", "%.0f" % free_mb), ("total MB", "%.0f" % (total / 1e6)),
              ("warn below MB", "%g" % min_free_mb)]
    if write_error:
        return Status(ERROR, "writing failed: %s" % write_error, values)
    if free_mb < min_free_mb:
        return Status(WARN, "%.0f MB free (below %g MB)" % (free_mb, min_free_mb), values)
    return Status(OK, "%.0f MB free" % free_mb, values)


def attach(updater, name: str, check: Callable[[], Status]) -> None:
    """Add the check to a diagnostic_updater.Updater as the task ``name``."""
    def task(stat):
        status = check()
        stat.summary(status.level, status.message)
        for key, value in status.values:
            stat.add(key, value)
        return stat
    updater.add(name, task)


def make_updater(period_s: float = 1.0):
    """A diagnostic_updater.Updater with the package's hardware id, updated every
    ``period_s`` by a rospy.Timer (kept on the updater); None where diagnostic_updater is
    not installed (the node then says so once and goes on)."""
    try:
        import diagnostic_updater
    except ImportError:
        return None
    import rospy
    updater = diagnostic_updater.Updater()
    updater.setHardwareID(HARDWARE_ID)
    updater.timer = rospy.Timer(rospy.Duration(period_s), lambda _event: updater.update())
    return updater
