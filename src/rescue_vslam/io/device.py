"""A V4L2 camera whose frames go on after an unplug, for every mode that reads a device (the
CLI's ``DeviceSource``, camera_node): :class:`ReopeningDevice`. After ``fail_reads`` failed
reads in a row the capture is released and reopened with back-off (0.5 s doubling to 5 s),
said once per outage (and once when frames come back); it ends only when ``should_stop()``
says so, and every wait checks that at least every 0.1 s (:func:`interruptible_wait`)."""

import time
from typing import Any, Callable, Iterator, Optional

import numpy as np

from rescue_vslam.errors import InputError

POLL_S = 0.1                 # how often a wait looks at should_stop


def interruptible_wait(seconds: float, should_stop: Callable[[], bool],
                       clock: Callable[[], float] = time.monotonic,
                       sleep: Callable[[float], None] = time.sleep) -> bool:
    """Wait ``seconds`` of wall time (not ROS time: a paused or looping bag's clock does not
    hold it up), looking at ``should_stop`` every POLL_S; True when it was told to stop."""
    deadline = clock() + seconds
    while not should_stop():
        left = deadline - clock()
        if left <= 0:
            return False
        sleep(min(POLL_S, left))
    return True


def _open_cv2(device: Any) -> Any:
    import cv2
    return cv2.VideoCapture(device)


class ReopeningDevice(object):
    """A V4L2 device (an index or a /dev/videoN path) whose frames (BGR uint8) go on after an
    unplug: see the module's text. ``open_capture(device)`` makes a cv2.VideoCapture-like
    object (read, isOpened, release, set, get); the first open must succeed (else an
    InputError), later ones are retried for as long as it takes."""

    kind = "device"

    def __init__(self, device: Any, width: int = 0, height: int = 0,
                 should_stop: Callable[[], bool] = lambda: False,
                 warn: Callable[[str], None] = lambda text: None,
                 info: Callable[[str], None] = lambda text: None,
                 open_capture: Callable[[Any], Any] = _open_cv2,
                 fail_reads: int = 5, retry_read_s: float = 0.1, first_backoff_s: float = 0.5,
                 max_backoff_s: float = 5.0,
                 wait: Optional[Callable[[float], bool]] = None,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self.device = device
        self.width, self.height = int(width), int(height)
        self.should_stop = should_stop
        self.warn, self.info = warn, info
        self.open_capture = open_capture
        self.fail_reads = max(1, int(fail_reads))
        self.retry_read_s = retry_read_s
        self.first_backoff_s, self.max_backoff_s = first_backoff_s, max_backoff_s
        self.wait = wait or (lambda seconds: interruptible_wait(seconds, should_stop))
        self.clock = clock
        self.outages = 0          # outages so far (each said once)
        self.reopens = 0          # reopen attempts so far
        self.capture = self._open()
        if self.capture is None:
            raise InputError("camera device %s cannot be opened" % (device,))
        fps = self.prop(5)        # cv2.CAP_PROP_FPS
        self.fps = fps if fps and np.isfinite(fps) and 0 < fps < 1000 else 30.0
        self.expected_count = 0

    def prop(self, prop: int) -> float:
        """A property of the open capture (cv2.CAP_PROP_*), 0 when it has none."""
        try:
            return float(self.capture.get(prop) or 0.0)
        except Exception:
            return 0.0

    def _open(self) -> Any:
        capture = self.open_capture(self.device)
        if capture is None or not capture.isOpened():
            if capture is not None:
                capture.release()
            return None
        if self.width:
            capture.set(3, self.width)     # cv2.CAP_PROP_FRAME_WIDTH
        if self.height:
            capture.set(4, self.height)    # cv2.CAP_PROP_FRAME_HEIGHT
        return capture

    def __iter__(self) -> Iterator[np.ndarray]:
        from rescue_vslam.io.media import to_bgr8
        failed = 0
        outage_since = None       # clock() when the frames stopped; None while they come
        backoff = self.first_backoff_s
        while not self.should_stop():
            if self.capture is None:                      # in an outage: reopen
                if self.wait(backoff):
                    return
                backoff = min(backoff * 2.0, self.max_backoff_s)
                self.reopens += 1
                self.capture = self._open()
                failed = 0
                continue
            ok, frame = self.capture.read()
            if ok and frame is not None and getattr(frame, "size", 0):
                if outage_since is not None:
                    self.info("camera device %s: frames again after %.1f s (%d reopen(s))"
                              % (self.device, self.clock() - outage_since, self.reopens))
                    outage_since = None
                    backoff = self.first_backoff_s
                failed = 0
                yield to_bgr8(frame)
                continue
            failed += 1
            if failed < self.fail_reads:
                if self.wait(self.retry_read_s):
                    return
                continue
            if outage_since is None:
                outage_since = self.clock()
                self.outages += 1
                self.reopens = 0
                self.warn("camera device %s: no frame in %d reads (unplugged?): reopening it, "
                          "every %.1f s growing to %.0f s, until it delivers again"
                          % (self.device, failed, self.first_backoff_s, self.max_backoff_s))
            self.capture.release()
            self.capture = None

    def close(self) -> None:
        if self.capture is not None:
            self.capture.release()
            self.capture = None


__all__ = ["POLL_S", "ReopeningDevice", "interruptible_wait"]
