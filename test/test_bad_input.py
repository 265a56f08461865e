"""Every bad input ends with exit 2 and one line naming the culprit, no traceback, and no
output folder left behind."""

import subprocess
import sys

import cv2
import numpy as np
import pytest
import yaml

from lib_helpers import ROOT, cli_env


def run_cli(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "rescue_vslam"] + [str(a) for a in args],
                          cwd=cwd or ROOT, env=cli_env(), capture_output=True, text=True,
                          timeout=300)


def assert_input_error(proc, *words):
    assert proc.returncode == 2, proc.stderr
    assert "Traceback" not in proc.stderr
    lines = [l for l in proc.stderr.splitlines() if l.startswith("error:")]
    assert len(lines) == 1, proc.stderr
    for word in words:
        assert word in lines[0], (word, lines[0])


@pytest.fixture
def files(tmp_path):
    empty = tmp_path / "empty.png"
    empty.write_bytes(b"")
    text = tmp_path / "notes.png"
    text.write_text("this is not an image\n")
    corrupt = tmp_path / "corrupt.png"
    ok, png = cv2.imencode(".png", np.full((40, 40, 3), 128, np.uint8))
    corrupt.write_bytes(png.tobytes()[:30])
    small = tmp_path / "small.png"
    cv2.imwrite(str(small), np.full((48, 64, 3), 100, np.uint8))
    small_mask = tmp_path / "mask_small.png"
    cv2.imwrite(str(small_mask), np.zeros((10, 10), np.uint8))
    fake_video = tmp_path / "fake.avi"
    fake_video.write_text("not a video at all\n" * 20)
    empty_video = tmp_path / "empty.mp4"
    empty_video.write_bytes(b"")
    return {k: str(v) for k, v in locals().items() if k not in ("tmp_path", "ok", "png")}


@pytest.mark.parametrize("case,words", [
    ("missing", ["image not found", "nope.png"]),
    ("folder", ["not a file"]),
    ("empty", ["empty", "empty.png"]),
    ("text", ["not a readable image", "notes.png"]),
    ("corrupt", ["not a readable image", "corrupt.png"]),
])
def test_bad_image(tmp_path, files, case, words):
    path = {"missing": str(tmp_path / "nope.png"), "folder": str(tmp_path),
            "empty": files["empty"], "text": files["text"], "corrupt": files["corrupt"]}[case]
    out = tmp_path / "out"
    assert_input_error(run_cli("image", path, "--out", out), *words)
    assert not out.exists()


@pytest.mark.parametrize("case,words", [
    ("missing", ["video not found"]),
    ("empty", ["video is empty", "empty.mp4"]),
    ("fake", ["fake.avi"]),
])
def test_bad_video(tmp_path, files, case, words):
    path = {"missing": str(tmp_path / "none.mp4"), "empty": files["empty_video"],
            "fake": files["fake_video"]}[case]
    out = tmp_path / "out"
    assert_input_error(run_cli("video", path, "--out", out), *words)
    assert not out.exists()


def test_bad_masks(tmp_path, files):
    out = tmp_path / "out"
    assert_input_error(run_cli("image", files["small"], "--mask", files["text"], "--out", out),
                       "mask", "notes.png")
    assert_input_error(run_cli("image", files["small"], "--mask", files["small_mask"], "--out", out),
                       "mask", "10x10", "64x48", "--resize-mask")
    assert_input_error(run_cli("image", files["small"], "--mask", tmp_path / "x.png", "--out", out),
                       "mask not found")
    assert not out.exists()


def test_resized_mask_accepted(tmp_path, files):
    out = tmp_path / "out"
    proc = run_cli("image", files["small"], "--mask", files["small_mask"], "--resize-mask",
                   "--out", out)
    assert proc.returncode == 0, proc.stderr
    assert (out / "navigation_map.png").is_file()


def test_missing_model_never_downloads(tmp_path, files):
    out = tmp_path / "out"
    proc = run_cli("image", files["small"], "--model", "yolo11n.pt", "--out", out, cwd=str(tmp_path))
    assert_input_error(proc, "model not found", "yolo11n.pt")
    assert not (tmp_path / "yolo11n.pt").exists() and not out.exists()
    assert "Downloading" not in proc.stderr + proc.stdout


@pytest.mark.parametrize("data,words", [
    ({"min_conf": 2}, ["'min_conf'"]), ({"w_path": -0.3}, ["'w_path'"]),
    ({"grid_rows": 0}, ["'grid_rows'"]), ({"nav_cols": "many"}, ["'nav_cols'"]),
    ({"colour": "red"}, ["unknown config key 'colour'"]),
])
def test_bad_config(tmp_path, files, data, words):
    cfg = tmp_path / "c.yaml"
    cfg.write_text(yaml.safe_dump(data))
    out = tmp_path / "out"
    assert_input_error(run_cli("image", files["small"], "--config", cfg, "--out", out), *words)
    assert not out.exists()


def test_bad_arguments(tmp_path, files):
    assert_input_error(run_cli("video", files["fake_video"], "--max-frames", "0"), "--max-frames")
    assert_input_error(run_cli("image"), "image")
    assert_input_error(run_cli("image", files["small"], "--speed", "3"), "--speed")
    assert_input_error(run_cli("teleport"), "teleport")


def test_an_output_path_that_is_a_file_is_one_input_error(tmp_path):
    from rescue_vslam.errors import InputError
    from rescue_vslam.io.outputs import check_output_dir, ensure_dir
    blocker = tmp_path / "out"
    blocker.write_text("not a folder")
    for check in (check_output_dir, ensure_dir):
        with pytest.raises(InputError, match="output path is not a folder: .*out"):
            check(str(blocker))
    assert blocker.read_text() == "not a folder"
    assert check_output_dir(str(tmp_path / "new")) == str(tmp_path / "new")
