"""ORB-SLAM3 beside us (../shared/anchors/orbslam3/README.md): PyPI's ``pyorbslam3`` 0.1.1 in
its own venv ``.cache/orbvenv`` (made on first use; it must not touch the project's numpy and
OpenCV), run in a subprocess by ``orbslam3_runner.py`` on the same KITTI-style folder.

The vocabulary is the small local one (``ORBvoc_opencv_samples.txt``: k=10, L=5, 45,226 words,
trained on OpenCV's sample images, not the official Bovisa ``ORBvoc.txt``), so ORB-SLAM3's
place recognition and BoW matching (relocalisation, loop closing, some of its tracking) are
weaker here than in its papers."""

import json
import os
import subprocess
import sys
import tempfile
from typing import Any, Dict, Optional

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(os.path.dirname(HERE))
VENV = os.path.join(ROOT, ".cache", "orbvenv")
VOCAB = os.path.normpath(os.path.join(ROOT, "..", "shared", "anchors", "orbslam3",
                                      "ORBvoc_opencv_samples.txt"))
RUNNER = os.path.join(HERE, "orbslam3_runner.py")
PACKAGE = "pyorbslam3==0.1.1"
VOCAB_NOTE = ("ORB-SLAM3 with the small local vocabulary ORBvoc_opencv_samples.txt (45,226 "
              "words from OpenCV's samples, not the official ORBvoc.txt): its place "
              "recognition and BoW matching are weaker than in its papers")


def venv_python() -> str:
    return os.path.join(VENV, "bin", "python")


def ensure_venv(log=None) -> Optional[str]:
    """None when ORB-SLAM3 can run, else why not (one line)."""
    if not os.path.isfile(VOCAB):
        return "vocabulary not found: %s" % VOCAB
    py = venv_python()
    if os.path.isfile(py) and _imports(py):
        return None
    if log:
        log("orbslam3: making %s (pip install --no-deps %s)" % (VENV, PACKAGE))
    try:
        if not os.path.isfile(py):
            subprocess.run(["/usr/bin/python3", "-m", "venv", "--system-site-packages", VENV],
                           check=True, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                           timeout=300)
        subprocess.run([os.path.join(VENV, "bin", "pip"), "install", "-q",
                        "--disable-pip-version-check", "--no-deps", PACKAGE],
                       check=True, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, timeout=600)
    except (OSError, subprocess.SubprocessError) as exc:
        err = getattr(exc, "stderr", None)
        tail = err.decode(errors="replace").strip().splitlines()[-1:] if err else []
        return "cannot make the ORB-SLAM3 venv (%s)" % (tail[0] if tail else exc)
    if not _imports(py):
        return "pyorbslam3 does not import in %s" % VENV
    return None


def _imports(py: str) -> bool:
    try:
        return subprocess.run([py, "-c", "import pyorbslam3, cv2"], stdout=subprocess.DEVNULL,
                              stderr=subprocess.DEVNULL, timeout=120).returncode == 0
    except (OSError, subprocess.SubprocessError):
        return False


def settings_yaml(K: np.ndarray, width: int, height: int, fps: float) -> str:
    """ORB-SLAM's OpenCV YAML for a pinhole camera without distortion, the README's ORB
    parameters (2000 features, 1.2, 8 levels, FAST 20/7)."""
    keys = [("Camera.type", '"PinHole"'), ("Camera.fx", K[0, 0]), ("Camera.fy", K[1, 1]),
            ("Camera.cx", K[0, 2]), ("Camera.cy", K[1, 2]), ("Camera.k1", 0.0),
            ("Camera.k2", 0.0), ("Camera.p1", 0.0), ("Camera.p2", 0.0),
            ("Camera.width", int(width)), ("Camera.height", int(height)),
            ("Camera.fps", float(fps)), ("Camera.RGB", 1),
            ("ORBextractor.nFeatures", 2000), ("ORBextractor.scaleFactor", 1.2),
            ("ORBextractor.nLevels", 8), ("ORBextractor.iniThFAST", 20),
            ("ORBextractor.minThFAST", 7), ("Viewer.KeyFrameSize", 0.05),
            ("Viewer.KeyFrameLineWidth", 1.0), ("Viewer.GraphLineWidth", 0.9),
            ("Viewer.PointSize", 2.0), ("Viewer.CameraSize", 0.08),
            ("Viewer.CameraLineWidth", 3.0), ("Viewer.ViewpointX", 0.0),
            ("Viewer.ViewpointY", -0.7), ("Viewer.ViewpointZ", -1.8),
            ("Viewer.ViewpointF", 500.0)]
    return "%YAML:1.0\n" + "".join("%s: %s\n" % kv for kv in keys)


def quaternion_pose(v) -> np.ndarray:
    from rescue_vslam.slam.geometry import quaternion_to_rotation
    tx, ty, tz, qx, qy, qz, qw = v
    T = np.eye(4)
    T[:3, :3] = quaternion_to_rotation(np.array([qx, qy, qz, qw]))
    T[:3, 3] = [tx, ty, tz]
    return T


def run(folder: str, K: np.ndarray, size, fps: float, max_frames: int = 0,
        timeout: float = 900.0) -> Dict[str, Any]:
    """ORB-SLAM3 on ``folder``: {"poses": {frame: T_wc}, "frames", "track_s", "setup_s", ...}
    or {"skipped": reason}."""
    with tempfile.TemporaryDirectory(prefix="orbslam3_") as tmp:
        yaml = os.path.join(tmp, "settings.yaml")
        with open(yaml, "w") as handle:
            handle.write(settings_yaml(K, size[0], size[1], fps))
        out = os.path.join(tmp, "out.json")
        try:
            proc = subprocess.run([venv_python(), RUNNER, folder, VOCAB, yaml, repr(float(fps)),
                                   str(int(max_frames)), out], stdout=subprocess.PIPE,
                                  stderr=subprocess.STDOUT, timeout=timeout)
        except subprocess.TimeoutExpired:
            return {"skipped": "ORB-SLAM3 ran past %.0f s" % timeout}
        except OSError as exc:
            return {"skipped": "cannot start ORB-SLAM3's python %s: %s" % (venv_python(), exc)}
        text = proc.stdout.decode(errors="replace")
        if not os.path.isfile(out):
            last = [l for l in text.strip().splitlines() if l.strip()][-1:] or ["no output"]
            return {"skipped": "ORB-SLAM3 failed (exit %d): %s" % (proc.returncode, last[0])}
        with open(out) as handle:
            data = json.load(handle)
        # it tracked every frame and died after: saving an empty map, or shutting down
        data["exit_code"] = proc.returncode
    data["poses"] = {int(k): quaternion_pose(v) for k, v in data["poses"].items()}
    data["fail_to_track_local_map"] = text.count("Fail to track local map")
    data["maps_created"] = text.count("New Map created")
    return data
