"""Helpers of the rostest test nodes in test/ros/ (imported from their own folder)."""

import os
import socket
import subprocess
import sys
import threading
import time

import rospy
from std_msgs.msg import Header

HERE = os.path.dirname(os.path.realpath(__file__))
PACKAGE_ROOT = os.path.dirname(os.path.dirname(HERE))
SCRIPTS = os.path.join(PACKAGE_ROOT, "scripts")
# test/ itself: the checks shared with the pytest tests (output_checks)
if os.path.dirname(HERE) not in sys.path:
    sys.path.append(os.path.dirname(HERE))
# the shared data: $RESCUE_SHARED_DATA, else $RESCUE_SHARED/data (./rescue exports it), else
# ../shared/data beside the checkout
SHARED_DATA = os.environ.get("RESCUE_SHARED_DATA") or os.path.join(
    os.environ.get("RESCUE_SHARED") or os.path.join(os.path.dirname(PACKAGE_ROOT), "shared"),
    "data")


def bus_image_path():
    from ultralytics.utils import ASSETS
    return str(ASSETS / "bus.jpg")


def default_video():
    return os.environ.get("RESCUE_VSLAM_VIDEO") or os.path.join(PACKAGE_ROOT, ".cache", "data",
                                                                "vtest.avi")


def image_msg(frame, stamp, frame_id, encoding=None):
    from rescue_vslam_ros.images import image_msg as make
    return make(frame, Header(stamp=stamp, frame_id=frame_id), encoding)


class Collector(object):
    """Every message of one topic, with the time it arrived."""

    def __init__(self, topic, msg_type, queue_size=100, **kwargs):
        self.lock = threading.Lock()
        self.messages = []
        self.sub = rospy.Subscriber(topic, msg_type, self._on, queue_size=queue_size, **kwargs)

    def _on(self, msg):
        with self.lock:
            self.messages.append((rospy.get_time(), msg))

    def all(self):
        with self.lock:
            return [m for _, m in self.messages]

    def count(self):
        with self.lock:
            return len(self.messages)

    def last(self):
        with self.lock:
            return self.messages[-1][1] if self.messages else None

    def wait_for(self, predicate, timeout):
        """The first message (oldest first, including those already in) satisfying predicate."""
        deadline = time.time() + timeout
        seen = 0
        while time.time() < deadline and not rospy.is_shutdown():
            with self.lock:
                new = [m for _, m in self.messages[seen:]]
                seen = len(self.messages)
            for msg in new:
                if predicate(msg):
                    return msg
            time.sleep(0.05)
        return None


def wait_connections(publisher, count, timeout):
    deadline = time.time() + timeout
    while publisher.get_num_connections() < count and time.time() < deadline:
        time.sleep(0.1)
    return publisher.get_num_connections()


def wait_subscribed(collectors, timeout):
    """Wait until each collector is connected to a publisher of its topic."""
    deadline = time.time() + timeout
    while time.time() < deadline:
        if all(c.sub.get_num_connections() > 0 for c in collectors):
            return True
        time.sleep(0.1)
    return False


def free_port():
    """A TCP port free now on 127.0.0.1 (a master of a test's own)."""
    sock = socket.socket()
    sock.bind(("127.0.0.1", 0))
    port = sock.getsockname()[1]
    sock.close()
    return port


def scenario_dir(seed, frames, env_var=None):
    """A rescue scenario folder of ``frames`` frames of ``seed``, generated into .cache/data/
    the first time (a few seconds to half a minute) and reused; ``env_var`` names an
    environment variable that points to another folder instead."""
    path = (os.environ.get(env_var) if env_var else None) or os.path.join(
        PACKAGE_ROOT, ".cache", "data", "scenario_seed%d_f%d" % (seed, frames))
    if not os.path.isfile(os.path.join(path, "scenario.json")):
        subprocess.run([sys.executable, "-m", "rescue_vslam.scenario", "--seed", str(seed),
                        "--frames", str(frames), "--out", path, "--overwrite", "--quiet"],
                       check=True, timeout=200)
    return path


def run_to_end(command, timeout, env=None):
    """Run ``command`` (stdout and stderr together) until it ends or ``timeout`` seconds, when
    it is terminated: (output, ended by itself, return code)."""
    proc = subprocess.Popen(command, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            universal_newlines=True)
    try:
        output, _ = proc.communicate(timeout=timeout)
        ended = True
    except subprocess.TimeoutExpired:
        proc.terminate()
        output, _ = proc.communicate()
        ended = False
    return output, ended, proc.returncode
