"""Outputs that survive (docs/interfaces.md §4): a killed writer leaves a playable video, a full
disk leaves whole CSV rows and one line saying what was saved, stop signals end a run that
writes what it did, an earlier run's outputs are never destroyed without --overwrite, and a
bad video is one line on stderr."""

import errno
import os
import re
import signal
import subprocess
import sys
import threading
import time

import cv2
import numpy as np
import pytest

from lib_helpers import ROOT, SHARED, cli_env
from output_checks import read_csv, textured, video_frames
from rescue_vslam.errors import InputError
from rescue_vslam.io import outputs
from rescue_vslam.io.outputs import (CSV_HEADER, AnnotatedVideo, OutputDir, RecommendationCsv,
                                     reference_indices)

KITTI = os.path.join(SHARED, "data", "kitti06_0000_0050")


def cli(*args, **kwargs):
    return subprocess.Popen([sys.executable, "-m", "rescue_vslam"] + [str(a) for a in args],
                            cwd=ROOT, env=cli_env(), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, **kwargs)


def run_cli(*args, timeout=300):
    proc = cli(*args)
    out, err = proc.communicate(timeout=timeout)
    return proc.returncode, out, err


def one_error_line(err, *words):
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("error:") and "Traceback" not in err, err
    for word in words:
        assert word in lines[0], (word, lines[0])
    return lines[0]


@pytest.fixture(autouse=True)
def own_signal_handlers():
    """cli.main installs its handlers: give pytest its own back."""
    saved = dict((s, signal.getsignal(s)) for s in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP))
    yield
    for sig, handler in saved.items():
        signal.signal(sig, handler)


# --- the crash-safe video -----------------------------------------------------------------

WRITER = r"""
import sys
sys.path.insert(0, sys.argv[3])
from rescue_vslam.io.outputs import AnnotatedVideo
from test_outputs_survive import textured
video = AnnotatedVideo(sys.argv[1], 10.0)
for i in range(int(sys.argv[2])):
    video.write(textured(768, 576, i))
    sys.stdout.write("%d\n" % (i + 1))
    sys.stdout.flush()
video.close()
sys.stdout.write("closed\n")
"""


@pytest.mark.parametrize("kill_after", [40, 150])
def test_a_writer_killed_by_sigkill_leaves_a_video_that_plays(tmp_path, kill_after):
    path = str(tmp_path / "annotated.mp4")
    env = cli_env()
    env["PYTHONPATH"] = os.path.join(ROOT, "test") + os.pathsep + env["PYTHONPATH"]
    proc = subprocess.Popen([sys.executable, "-c", WRITER, path, "1000", os.path.join(ROOT, "src")],
                            env=env, stdout=subprocess.PIPE, text=True)
    written = 0
    for line in proc.stdout:
        written = int(line)
        if written >= kill_after:
            proc.kill()          # SIGKILL: no finally, no release(), no index
            break
    proc.wait()
    assert written == kill_after
    assert not os.path.exists(path)
    count, size = video_frames(str(tmp_path / "annotated.mkv"))
    assert size == (768, 576)
    # up to its last seconds: 256 KB of FFmpeg's buffer, at most ~2 s at 10 fps here
    assert kill_after - 20 <= count <= kill_after, (count, kill_after)


def test_a_clean_close_gives_the_mp4_and_a_size_change_a_new_segment(tmp_path):
    video = AnnotatedVideo(str(tmp_path / "annotated.mp4"), 10.0)
    for i in range(7):
        video.write(textured(320, 240, i))
    assert os.path.exists(str(tmp_path / "annotated.mkv"))
    for i in range(5):
        video.write(textured(200, 100, i))
    assert os.path.exists(str(tmp_path / "annotated.mp4"))     # the first segment is done
    files = video.close()
    assert [os.path.basename(f) for f in files] == ["annotated.mp4", "annotated-001.mp4"]
    assert video_frames(files[0]) == (7, (320, 240))
    assert video_frames(files[1]) == (5, (200, 100))
    capture = cv2.VideoCapture(files[0], cv2.CAP_FFMPEG)
    assert int(capture.get(cv2.CAP_PROP_FRAME_COUNT)) == 7       # an indexed MP4
    capture.release()
    assert sorted(os.listdir(str(tmp_path))) == ["annotated-001.mp4", "annotated.mp4"]


def test_without_ffmpeg_the_playable_recording_stays(tmp_path, monkeypatch):
    monkeypatch.setattr(outputs.shutil, "which", lambda name: None)
    said = []
    video = AnnotatedVideo(str(tmp_path / "annotated.mp4"), 10.0, warn=said.append)
    for i in range(6):
        video.write(textured(320, 240, i))
    assert video.close() == [str(tmp_path / "annotated.mkv")]
    assert said and "annotated.mp4 kept as annotated.mkv" in said[0] and "ffmpeg" in said[0]
    assert video_frames(str(tmp_path / "annotated.mkv")) == (6, (320, 240))


# --- the CSV on a full disk -----------------------------------------------------------------

def test_a_failing_csv_write_leaves_whole_rows(tmp_path, monkeypatch, config):
    from rescue_vslam.planning.plan import plan_frame
    from rescue_vslam.detection.detector import make_detection
    dets = [make_detection(0, "person", 0.9, 10, 10, 50, 90),
            make_detection(0, "person", 0.8, 100, 20, 140, 100)]
    plan = plan_frame(dets, 200, 120, config)
    path = str(tmp_path / "recommendations.csv")
    out = RecommendationCsv(path)
    for index in range(3):
        out.write_frame(index, plan)
    real_write = os.write

    def half_then_full(fd, data):     # the disk fills in the middle of a frame's rows
        real_write(fd, bytes(data[:len(data) // 2]))
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(outputs.os, "write", half_then_full)
    with pytest.raises(OSError) as info:
        out.write_frame(3, plan)
    assert info.value.errno == errno.ENOSPC and info.value.filename == path
    monkeypatch.setattr(outputs.os, "write", real_write)
    out.write_frame(4, plan)          # space again: the file goes on after the last whole frame
    out.close()
    text, header, rows = read_csv(path)
    assert header == CSV_HEADER and text.endswith("\n")
    assert [int(r[0]) for r in rows] == [0, 0, 1, 1, 2, 2, 4, 4]
    assert all(len(r) == len(CSV_HEADER) for r in rows)
    with pytest.raises(FileExistsError):       # never opened over an earlier file
        RecommendationCsv(path)


def test_a_full_disk_is_one_line_saying_what_was_saved(tmp_path, monkeypatch, capsys, vtest_path):
    from rescue_vslam.app import cli
    original = RecommendationCsv.write_frame

    def fill_at_frame_12(self, index, plan):
        if index == 12:
            raise OSError(errno.ENOSPC, "No space left on device", self.path)
        original(self, index, plan)

    monkeypatch.setattr(RecommendationCsv, "write_frame", fill_at_frame_12)
    out = tmp_path / "out"
    assert cli.main(["video", vtest_path, "--out", str(out), "--max-frames", "40",
                     "--no-progress"]) == 2
    err = capsys.readouterr().err
    line = one_error_line(err, "No space left on device", "recommendations.csv", str(out))
    assert re.search(r"saved in .*: .*annotated\.mp4.*recommendations\.csv \(frames 0-11\)", line)
    _, _, rows = read_csv(str(out / "recommendations.csv"))
    assert sorted(set(int(r[0]) for r in rows)) == list(range(12))
    assert video_frames(str(out / "annotated.mp4"))[0] == 12


def _mount_tmpfs(folder, size):
    os.makedirs(folder)
    proc = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=%s" % size, "tmpfs", folder],
                          capture_output=True)
    return proc.returncode == 0


def test_a_really_full_disk_through_the_cli(tmp_path, vtest_path):
    disk = str(tmp_path / "disk")
    if os.geteuid() != 0 or not _mount_tmpfs(disk, "4m"):
        pytest.skip("cannot mount a small tmpfs here (needs root)")
    try:
        out = os.path.join(disk, "out")
        code, _, err = run_cli("video", vtest_path, "--out", out, "--max-frames", "200",
                               "--no-progress")
        assert code == 2, err
        line = one_error_line(err, "No space left on device", "saved in %s" % out)
        assert "recommendations.csv (frames 0-" in line
        text, header, rows = read_csv(os.path.join(out, "recommendations.csv"))
        assert header == CSV_HEADER and text.endswith("\n")
        assert all(len(r) == len(CSV_HEADER) for r in rows)
        last = int(re.search(r"frames 0-(\d+)", line).group(1))
        assert int(rows[-1][0]) == last
        # the video of the frames before the disk filled plays (kept as the recording: the
        # remux into annotated.mp4 needs room the disk does not have)
        names = os.listdir(out)
        video = "annotated.mp4" if "annotated.mp4" in names else "annotated.mkv"
        assert video in line
        assert video_frames(os.path.join(out, video))[0] > 0
    finally:
        subprocess.run(["umount", disk])


# --- stop signals -----------------------------------------------------------------------------

def wait_csv_frames(path, count, proc, timeout=240):
    deadline = time.time() + timeout
    while time.time() < deadline and proc.poll() is None:
        try:
            _, _, rows = read_csv(path)
            if len(set(r[0] for r in rows)) >= count:
                return True
        except (OSError, IndexError):
            pass
        time.sleep(0.2)
    return False


@pytest.mark.parametrize("sig,status", [(signal.SIGINT, 130), (signal.SIGTERM, 143),
                                        (signal.SIGHUP, 129)])
def test_video_mode_stops_on_a_signal_and_keeps_what_it_did(tmp_path, vtest_path, sig, status):
    out = tmp_path / "out"
    proc = cli("video", vtest_path, "--out", out, "--no-progress")
    assert wait_csv_frames(str(out / "recommendations.csv"), 6, proc), proc.communicate()
    proc.send_signal(sig)
    stdout, err = proc.communicate(timeout=120)
    assert proc.returncode == status, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("interrupted (%s)" % signal.Signals(sig).name)
    processed = int(re.search(r"cover the (\d+) frame", lines[0]).group(1))
    assert 6 <= processed < 795
    assert "%d frame(s)" % processed in stdout          # the summary is printed too
    _, _, rows = read_csv(str(out / "recommendations.csv"))
    frames = sorted(set(int(r[0]) for r in rows))
    assert frames[-1] <= processed - 1 and len(frames) >= processed - 2
    count, _ = video_frames(str(out / "annotated.mp4"))
    assert count == processed
    assert not [n for n in os.listdir(str(out)) if n.endswith(".mkv") or n.startswith(".")]
    refs = sorted(os.listdir(str(out / "reference")))
    assert refs[0] == "frame_000000" and refs[-1] == "frame_%06d" % (processed - 1)


def test_slam_mode_writes_what_it_did_on_sigint(tmp_path):
    if not os.path.isdir(KITTI):
        pytest.skip("no KITTI frames")
    out = tmp_path / "out"
    proc = cli("slam", os.path.join(KITTI, "image_l"), "--calib", os.path.join(KITTI, "calib.txt"),
               "--out", out, "--progress")
    seen = []

    def read_err():
        while True:
            chunk = proc.stderr.read(1)
            if not chunk:
                return
            seen.append(chunk)

    reader = threading.Thread(target=read_err)
    reader.start()
    deadline = time.time() + 240
    while time.time() < deadline and proc.poll() is None:
        done = re.findall(r"(\d+)/\d+ \[", "".join(seen))
        if done and int(done[-1]) >= 12:
            break
        time.sleep(0.1)
    proc.send_signal(signal.SIGINT)
    stdout = proc.stdout.read()
    proc.wait(120)
    reader.join()
    err = "".join(seen)
    assert proc.returncode == 130, err
    frames = int(re.search(r"frames=(\d+)", stdout).group(1))
    assert 12 <= frames < 51
    assert "interrupted (SIGINT): the outputs in %s cover the %d frame(s)" % (out, frames) in err
    assert sorted(os.listdir(str(out))) == ["keyframes_tum.txt", "map_points.ply",
                                           "trajectory.png", "trajectory_tum.txt"]
    poses = np.loadtxt(str(out / "trajectory_tum.txt"), ndmin=2)
    assert 0 < len(poses) <= frames and poses[-1, 0] <= (frames - 1) / 10.0 + 1e-6


# --- earlier runs are never destroyed ---------------------------------------------------------

def test_each_mode_refuses_a_folder_with_outputs_unless_overwrite(tmp_path, assets_dir,
                                                                   vtest_path):
    out = tmp_path / "run"
    out.mkdir()
    (out / "recommendations.csv").write_text("frame,rank\n0,1\n")
    (out / "notes.txt").write_text("mine")
    calib = os.path.join(KITTI, "calib.txt")
    for args in (["image", os.path.join(assets_dir, "bus.jpg")], ["video", vtest_path],
                 ["slam", os.path.join(KITTI, "image_l"), "--calib", calib],
                 ["mission", os.path.join(KITTI, "image_l"), "--calib", calib]):
        code, _, err = run_cli(*(args + ["--out", out]))
        assert code == 2, err
        one_error_line(err, "output folder %s already holds" % out, "recommendations.csv",
                       "--overwrite")
    assert (out / "recommendations.csv").read_text() == "frame,rank\n0,1\n"
    # a source that is an output of DIR is never moved aside by --overwrite
    with pytest.raises(InputError, match="is an output of folder"):
        OutputDir(str(out), overwrite=True, inputs=[str(out / "recommendations.csv")])
    # an empty folder or a folder of other files is fine
    OutputDir(str(tmp_path / "new"))
    assert not (tmp_path / "new").exists()       # (checked without leaving a folder behind)
    (tmp_path / "other").mkdir()
    (tmp_path / "other" / "notes.txt").write_text("mine")
    OutputDir(str(tmp_path / "other"))


def test_overwrite_replaces_the_earlier_run_and_no_stale_reference_stays(tmp_path, vtest_path,
                                                                         config, detector):
    from rescue_vslam.app.modes import run_video
    out = str(tmp_path / "out")
    run_video(vtest_path, OutputDir(out), config, max_frames=30, detector=detector,
              progress=False)
    assert sorted(os.listdir(os.path.join(out, "reference"))) == \
        ["frame_%06d" % i for i in reference_indices(30)]
    (tmp_path / "out" / "notes.txt").write_text("mine")
    with pytest.raises(InputError, match="already holds"):
        OutputDir(out)
    run_video(vtest_path, OutputDir(out, overwrite=True), config, max_frames=10,
              detector=detector, progress=False)
    assert sorted(os.listdir(os.path.join(out, "reference"))) == \
        ["frame_%06d" % i for i in reference_indices(10)]      # 0 2 5 7 9: none of 14 22 29
    assert sorted(os.listdir(out)) == ["annotated.mp4", "notes.txt", "recommendations.csv",
                                       "reference"]
    assert video_frames(os.path.join(out, "annotated.mp4"))[0] == 10


def test_overwrite_moves_the_earlier_run_aside_until_the_new_one_ends(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / "trajectory_tum.txt").write_text("old")
    (out / "reference").mkdir()
    (out / ".annotated.mp4.x1y2").write_text("debris of a killed remux")
    folder = OutputDir(str(out), overwrite=True)
    assert (out / "trajectory_tum.txt").read_text() == "old"      # nothing moved by the check
    folder.begin()
    # a run killed now leaves the earlier outputs whole, aside
    assert sorted(os.listdir(str(out / ".previous"))) == [".annotated.mp4.x1y2", "reference",
                                                          "trajectory_tum.txt"]
    assert os.listdir(str(out)) == [".previous"]
    (out / "trajectory_tum.txt").write_text("new")
    folder.end()
    assert sorted(os.listdir(str(out))) == ["trajectory_tum.txt"]
    assert (out / "trajectory_tum.txt").read_text() == "new"


@pytest.mark.parametrize("case", ["same", "inside", "file", "unwritable", "under_a_file"])
def test_slam_and_mission_check_out_before_the_run(tmp_path, case):
    if not os.path.isdir(KITTI):
        pytest.skip("no KITTI frames")
    images = os.path.join(KITTI, "image_l")
    blocker = tmp_path / "file"
    blocker.write_text("x")
    out = {"same": images, "inside": os.path.join(images, "out"), "file": str(blocker),
           "unwritable": "/proc/rescue_out", "under_a_file": str(blocker / "out")}[case]
    words = {"same": ["is the source"], "inside": ["inside the source folder"],
             "file": ["not a folder"], "unwritable": ["cannot write in output folder"],
             "under_a_file": ["cannot write in output folder"]}[case]
    for mode in ("slam", "mission"):
        code, _, err = run_cli(mode, images, "--calib", os.path.join(KITTI, "calib.txt"),
                               "--out", out)
        assert code == 2, err
        one_error_line(err, out, *words)
    assert not os.path.exists(os.path.join(images, "out"))
    assert blocker.read_text() == "x"


def test_recorder_run_folders_are_new_and_latest_follows(tmp_path):
    base = str(tmp_path / "robot")
    now = time.mktime((2026, 12, 16, 21, 5, 9, 0, 0, -1))
    first = outputs.new_run_folder(base, now)
    second = outputs.new_run_folder(base, now)     # the same second: a suffix
    assert os.path.basename(first) == "20261216-210509"
    assert os.path.basename(second) == "20261216-210509-1"
    assert outputs.point_latest(base, first) is None
    assert os.readlink(os.path.join(base, "latest")) == "20261216-210509"
    assert outputs.point_latest(base, second) is None
    assert os.path.realpath(os.path.join(base, "latest")) == os.path.realpath(second)
    assert sorted(os.listdir(base)) == ["20261216-210509", "20261216-210509-1", "latest"]


# --- a bad video is one line ------------------------------------------------------------------

@pytest.mark.parametrize("name,content", [("notes.mp4", "this is not a video\n" * 30),
                                          ("half.avi", None)])
def test_a_bad_video_prints_exactly_one_line(tmp_path, vtest_path, name, content):
    path = tmp_path / name
    if content is None:      # the first 4 KB of a real AVI: a header and no frame
        with open(vtest_path, "rb") as handle:
            path.write_bytes(handle.read(4096))
    else:
        path.write_text(content)
    for args in (["video", path], ["slam", path, "--calib", os.path.join(KITTI, "calib.txt")]):
        code, out, err = run_cli(*(args + ["--out", tmp_path / "out"]))
        assert code == 2
        one_error_line(err, str(path))
        assert not (tmp_path / "out").exists()


def test_mission_writes_every_file_for_the_frames_done_on_sigterm(tmp_path):
    scenario = os.path.join(ROOT, ".cache", "scenario")
    if not os.path.isfile(os.path.join(scenario, "scenario.json")):
        pytest.skip("no rescue scenario (./rescue setup makes it)")
    out = tmp_path / "out"
    proc = cli("mission", os.path.join(scenario, "images"), "--calib",
               os.path.join(scenario, "calib.txt"), "--out", out, "--max-frames", "200",
               "--no-progress")
    assert wait_csv_frames(str(out / "recommendations.csv"), 8, proc), proc.communicate()
    proc.send_signal(signal.SIGTERM)
    stdout, err = proc.communicate(timeout=180)
    assert proc.returncode == 143, err
    frames = int(re.search(r"frames=(\d+)", stdout).group(1))
    assert 8 <= frames < 200
    assert err.strip().splitlines()[-1] == (
        "interrupted (SIGTERM): the outputs in %s cover the %d frame(s) done" % (out, frames))
    assert {"trajectory_tum.txt", "keyframes_tum.txt", "map_points.ply", "survivors.csv",
            "recommendations.csv", "annotated.mp4", "mission_map.png"} <= set(os.listdir(str(out)))
    assert video_frames(str(out / "annotated.mp4"))[0] == frames
    _, header, _ = read_csv(str(out / "survivors.csv"))
    assert header[0] == "id"


def test_whole_files_are_fsynced_before_their_rename(tmp_path, monkeypatch):
    events = []
    real_fsync, real_replace = os.fsync, os.replace
    monkeypatch.setattr(outputs.os, "fsync", lambda fd: (events.append("fsync"), real_fsync(fd)))
    monkeypatch.setattr(outputs.os, "replace",
                        lambda a, b: (events.append("rename"), real_replace(a, b)))
    target = str(tmp_path / "trajectory_tum.txt")
    outputs.atomic_write_bytes(target, b"0.0 0 0 0 0 0 0 1\n")
    # the file's data, then the rename, then the folder's entry
    assert events == ["fsync", "rename", "fsync"]
    with open(target, "rb") as handle:
        assert handle.read() == b"0.0 0 0 0 0 0 0 1\n"
    assert os.listdir(str(tmp_path)) == ["trajectory_tum.txt"]
