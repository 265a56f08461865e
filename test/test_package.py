"""The package as a catkin package: lint-clean, Python 3.8 compatible, ROS-free library."""

import os
import re
import shutil
import subprocess
import xml.etree.ElementTree as ET

import pytest

from lib_helpers import ROOT, SRC

LIB = os.path.join(SRC, "rescue_vslam")


def test_package_xml_format3_with_real_keys():
    root = ET.parse(os.path.join(ROOT, "package.xml")).getroot()
    assert root.get("format") == "3" and root.findtext("name") == "rescue_vslam"
    assert root.findtext("license").startswith("AGPL-3.0")
    deps = {e.text for e in root if e.tag.endswith("depend")}
    for key in ["python3-opencv", "python3-numpy", "python3-matplotlib", "python3-yaml",
                "python3-scipy", "rospy", "tf2_ros", "nav_msgs", "sensor_msgs",
                "message_generation", "message_runtime", "rosbag"]:
        assert key in deps, key
    # no "-pip" keys: rosdep would pip-install Ultralytics with its dependencies, which can
    # replace a Jetson's OpenCV and torch (the pip steps are documented instead)
    assert not [key for key in deps if key.endswith("-pip")], deps


def test_every_script_installed():
    cmake = open(os.path.join(ROOT, "CMakeLists.txt")).read()
    block = re.search(r"catkin_install_python\((.*?)\)", cmake, re.S).group(1)
    listed = set(re.findall(r"scripts/(\S+)", block))
    scripts = {name for name in os.listdir(os.path.join(ROOT, "scripts"))
               if os.access(os.path.join(ROOT, "scripts", name), os.X_OK)}
    assert scripts and scripts == listed


def test_library_is_ros_free():
    offenders = []
    for folder, _, names in os.walk(LIB):
        for name in names:
            if name.endswith(".py"):
                text = open(os.path.join(folder, name)).read()
                if re.search(r"^\s*(import|from)\s+(rospy|rosgraph|tf2_ros|cv_bridge|\w+_msgs)\b",
                             text, re.M):
                    offenders.append(name)
    assert offenders == []


@pytest.mark.skipif(shutil.which("catkin_lint") is None, reason="catkin-lint not installed")
def test_catkin_lint_clean():
    # lint the workspace's view of the package (.ws/src/rescue_vslam), whose folder name is the
    # package name, as in any catkin workspace
    path = os.path.join(ROOT, ".ws", "src", "rescue_vslam")
    if not os.path.isdir(path):
        pytest.skip("no catkin workspace (./rescue setup makes .ws)")
    proc = subprocess.run(["catkin_lint", "-W2", "--strict", path], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "found 0 problems" in proc.stdout + proc.stderr


def test_python38_compatible():
    vermin = shutil.which("vermin")
    if vermin is None:
        pytest.skip("vermin not installed")
    dirs = [d for d in ("src", "scripts", "test", "bench") if os.path.isdir(os.path.join(ROOT, d))]
    proc = subprocess.run([vermin, "-t=3.8-", "--violations", "--no-tips", "--no-parse-comments"]
                          + dirs, cwd=ROOT, capture_output=True, text=True)
    assert proc.returncode == 0, proc.stdout + proc.stderr
