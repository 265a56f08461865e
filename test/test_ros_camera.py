"""camera_node's helpers (rescue_vslam_ros.camera) with a fake capture: a V4L2 device that is
unplugged is reopened with back-off and said once per outage, a stop request ends every
wait, and camera_info follows the frames' size. Needs sensor_msgs (./rescue env)."""

import threading

import numpy as np
import pytest

try:
    from sensor_msgs.msg import CameraInfo
    from rescue_vslam_ros import camera
except ImportError as exc:
    pytest.skip("ROS messages not importable (%s): run through ./rescue test or ./rescue env"
                % exc, allow_module_level=True)

from rescue_vslam.errors import InputError


class FakeCamera(object):
    """A device whose plug the test pulls: ``plugged`` False makes reads fail and opens fail
    (after ``opens_failing`` more attempts it is plugged in again)."""

    def __init__(self):
        self.plugged = True
        self.frame_no = 0
        self.opens = 0
        self.unplug_after = None      # frame count at which the plug is pulled
        self.opens_failing = 0        # failed opens before it comes back
        self.open_captures = 0

    def open(self, device):
        self.opens += 1
        if not self.plugged:
            if self.opens_failing > 0:
                self.opens_failing -= 1
                return FakeCapture(self, opened=False)
            self.plugged = True
        self.open_captures += 1
        return FakeCapture(self, opened=True)


class FakeCapture(object):
    def __init__(self, cam, opened):
        self.cam, self.opened, self.released = cam, opened, False

    def isOpened(self):
        return self.opened

    def read(self):
        cam = self.cam
        if not self.opened or self.released or not cam.plugged:
            return False, None
        if cam.unplug_after is not None and cam.frame_no >= cam.unplug_after:
            cam.plugged = False
            cam.unplug_after = None
            return False, None
        cam.frame_no += 1
        return True, np.full((4, 6, 3), cam.frame_no % 256, np.uint8)

    def release(self):
        self.released = True

    def set(self, prop, value):
        return True

    def get(self, prop):
        return 15.0 if prop == 5 else 0.0


def device(cam, waits, warns, infos, stop=lambda: False):
    def wait(seconds):
        waits.append(seconds)
        return stop()
    return camera.ReopeningDevice(0, should_stop=stop, warn=warns.append, info=infos.append,
                                  open_capture=cam.open, wait=wait, clock=lambda: 0.0)


def take(iterator, n):
    return [next(iterator) for _ in range(n)]


def test_unplug_is_reopened_with_backoff_and_said_once():
    cam = FakeCamera()
    waits, warns, infos = [], [], []
    dev = device(cam, waits, warns, infos)
    assert dev.fps == 15.0
    cam.unplug_after, cam.opens_failing = 3, 6
    frames = take(iter(dev), 6)
    # every frame delivered, in order, across the outage (none made up, none repeated)
    assert [int(f[0, 0, 0]) for f in frames] == [1, 2, 3, 4, 5, 6]
    assert all(f.dtype == np.uint8 and f.shape == (4, 6, 3) for f in frames)
    # 4 quick retries (5 failed reads in all), then reopen waits doubling to the 5 s cap
    assert waits == [0.1] * 4 + [0.5, 1.0, 2.0, 4.0, 5.0, 5.0, 5.0]
    assert cam.opens == 1 + 7 and cam.open_captures == 2
    assert len(warns) == 1 and "reopening" in warns[0]
    assert len(infos) == 1 and "7 reopen(s)" in infos[0]


def test_each_outage_is_said_once_and_the_backoff_starts_again():
    cam = FakeCamera()
    waits, warns, infos = [], [], []
    frames = iter(device(cam, waits, warns, infos))
    cam.unplug_after, cam.opens_failing = 2, 1
    take(frames, 3)
    cam.unplug_after, cam.opens_failing = 4, 2
    take(frames, 2)
    assert len(warns) == 2 and len(infos) == 2
    assert waits == [0.1] * 4 + [0.5, 1.0] + [0.1] * 4 + [0.5, 1.0, 2.0]


def test_a_device_that_opens_but_never_delivers_keeps_being_reopened():
    cam = FakeCamera()
    waits, warns, infos = [], [], []
    stop = {"now": False}

    def wait(seconds):
        waits.append(seconds)
        if len(waits) > 40:
            stop["now"] = True
        return stop["now"]
    dev = camera.ReopeningDevice(0, should_stop=lambda: stop["now"], warn=warns.append,
                                 info=infos.append, open_capture=cam.open, wait=wait)
    cam.unplug_after = 0
    cam.opens_failing = 10 ** 6
    assert list(dev) == []                   # ends only because it was told to stop
    assert len(warns) == 1 and infos == []
    assert max(waits) == 5.0


def test_first_open_failing_is_an_input_error():
    cam = FakeCamera()
    cam.plugged, cam.opens_failing = False, 1
    with pytest.raises(InputError, match="cannot be opened"):
        camera.ReopeningDevice(3, open_capture=cam.open)


def test_stop_ends_a_real_reopening_wait_from_another_thread():
    """The node's case: SIGINT (rospy.is_shutdown) while the device is being reopened, with
    the real wall-clock wait."""
    cam = FakeCamera()
    stop = threading.Event()
    warns = []
    dev = camera.ReopeningDevice(0, should_stop=stop.is_set, warn=warns.append,
                                 open_capture=cam.open, first_backoff_s=60.0,
                                 max_backoff_s=60.0, retry_read_s=0.01)
    cam.unplug_after, cam.opens_failing = 1, 10 ** 6
    got = []
    worker = threading.Thread(target=lambda: got.extend(dev))
    worker.daemon = True
    worker.start()
    while not warns and worker.is_alive():
        stop.wait(0.01)
    assert warns, "the outage was not reported"
    stop.set()                                # now in a 60 s back-off
    worker.join(30.0)                         # (a hang guard, not a timing claim)
    assert not worker.is_alive() and len(got) == 1


def test_interruptible_wait_counts_wall_time():
    now = {"t": 0.0}
    sleeps = []

    def sleep(seconds):
        sleeps.append(seconds)
        now["t"] += seconds
    assert camera.interruptible_wait(0.35, lambda: False, clock=lambda: now["t"],
                                     sleep=sleep) is False
    assert sleeps == pytest.approx([0.1, 0.1, 0.1, 0.05])
    assert camera.interruptible_wait(5.0, lambda: True, sleep=sleep) is True


# camera_info -------------------------------------------------------------------------------

def calibration(width=1280, height=720):
    info = CameraInfo(width=width, height=height, distortion_model="plumb_bob")
    info.K = [900.0, 0.0, 640.0, 0.0, 910.0, 360.0, 0.0, 0.0, 1.0]
    info.P = [900.0, 0.0, 640.0, 12.0, 0.0, 910.0, 360.0, 0.0, 0.0, 0.0, 1.0, 0.0]
    info.D = [0.1, -0.2, 0.0, 0.0, 0.0]
    return info


def test_uncalibrated_camera_info_follows_every_size():
    follower = camera.CameraInfoFollower(None, "cam")
    a = follower.for_frame(640, 480)
    b = follower.for_frame(320, 200)
    assert (a.width, a.height, b.width, b.height) == (640, 480, 320, 200)
    assert not any(a.K) and not any(b.K) and a.header.frame_id == "cam"
    assert follower.for_frame(640, 480) is a


def test_calibrated_size_is_kept_and_a_scaled_size_scales_k_and_p():
    follower = camera.CameraInfoFollower(calibration(), "cam")
    same = follower.for_frame(1280, 720)
    assert list(same.K) == calibration().K and follower.notes == []
    half = follower.for_frame(640, 360)
    assert (half.width, half.height) == (640, 360)
    assert list(half.K) == pytest.approx([450.0, 0, 320.0, 0, 455.0, 180.0, 0, 0, 1.0])
    assert list(half.P) == pytest.approx([450.0, 0, 320.0, 6.0, 0, 455.0, 180.0, 0, 0, 0, 1, 0])
    assert list(half.D) == calibration().D                   # distortion does not scale
    assert len(follower.notes) == 1 and "640x360" in follower.notes[0]
    assert list(follower.for_frame(1280, 720).K) == calibration().K   # the original is kept


def test_another_aspect_ratio_is_refused():
    follower = camera.CameraInfoFollower(calibration(), "cam")
    with pytest.raises(InputError, match="camera_info: frames are 640x480 .* 1280x720"):
        follower.for_frame(640, 480)


def test_calibration_without_a_size_takes_the_first_frames():
    follower = camera.CameraInfoFollower(calibration(0, 0), "cam")
    first = follower.for_frame(1280, 720)
    assert (first.width, first.height) == (1280, 720) and list(first.K) == calibration().K
    assert follower.for_frame(2560, 1440).K[0] == pytest.approx(1800.0)
