"""The one media layer: image folders, video files and devices through open_frames, BGR or
grey, with one-line InputErrors."""

import os

import cv2
import numpy as np
import pytest

from rescue_vslam.errors import InputError
from rescue_vslam.io import media


def picture(seed, size=(40, 64)):
    return np.random.default_rng(seed).integers(0, 255, size + (3,), dtype=np.uint8)


@pytest.fixture
def folder(tmp_path):
    """Five frames under unsorted names and mixed formats, and a file that is no image."""
    path = tmp_path / "frames"
    path.mkdir()
    for seed, name in [(3, "c.png"), (1, "a.png"), (4, "d.webp"), (2, "b.bmp"), (5, "e.PNG")]:
        assert cv2.imwrite(str(path / name), picture(seed))
    (path / "notes.txt").write_text("not a frame")
    return str(path)


@pytest.fixture
def video(tmp_path):
    path = str(tmp_path / "clip.avi")
    writer = cv2.VideoWriter(path, cv2.VideoWriter_fourcc(*"MJPG"), 12, (64, 40))
    for seed in range(6):
        writer.write(picture(seed))
    writer.release()
    return path


def test_one_extension_list():
    assert ".webp" in media.IMAGE_EXTENSIONS and ".pgm" in media.IMAGE_EXTENSIONS
    with pytest.raises(ImportError):
        import rescue_vslam.io.sources  # noqa: F401  (the second reader is gone)


def test_folder_sorted_by_name_bgr_and_grey(folder):
    source = media.open_frames(folder)
    assert isinstance(source, media.ImageFolderSource) and source.kind == "folder"
    names = [os.path.basename(f) for f in source.files]
    assert names == ["a.png", "b.bmp", "c.png", "d.webp", "e.PNG"]
    assert (source.size, source.fps, source.expected_count) == ((64, 40), 10.0, 5)
    frames = list(source)
    for name, frame in zip(names, frames):
        assert frame.dtype == np.uint8 and frame.shape == (40, 64, 3)
        assert np.array_equal(frame, cv2.imread(os.path.join(folder, name)))
    assert [i for i, _ in source.frames()] == [0, 1, 2, 3, 4]
    assert len(list(source)) == 5                                  # a second pass (loop)
    grey = media.open_frames(folder, max_frames=3, colour="grey")
    frames = list(grey)
    assert len(frames) == 3 and grey.expected_count == 3
    for name, frame in zip(names, frames):
        assert frame.shape == (40, 64)
        assert np.array_equal(frame, cv2.imread(os.path.join(folder, name), cv2.IMREAD_GRAYSCALE))


def test_grey_and_bgra_files_in_a_folder(tmp_path):
    path = tmp_path / "mixed"
    path.mkdir()
    colour = picture(9)
    cv2.imwrite(str(path / "0.png"), cv2.cvtColor(colour, cv2.COLOR_BGR2GRAY))
    cv2.imwrite(str(path / "1.png"), cv2.cvtColor(colour, cv2.COLOR_BGR2BGRA))
    bgr = list(media.open_frames(str(path)))
    assert [f.shape for f in bgr] == [(40, 64, 3)] * 2
    assert np.array_equal(bgr[1], colour)
    grey = list(media.open_frames(str(path), colour="grey"))
    assert [f.shape for f in grey] == [(40, 64)] * 2


def test_video_bgr_grey_and_passes(video):
    source = media.open_frames(video)
    assert isinstance(source, media.VideoSource) and source.kind == "video"
    assert (source.size, source.fps, source.frame_count, source.expected_count) == (
        (64, 40), 12.0, 6, 6)
    first = list(source)
    assert len(first) == 6 and first[0].shape == (40, 64, 3) and source.frames_read == 6
    second = list(source)                                          # a second pass (loop)
    assert all(np.array_equal(a, b) for a, b in zip(first, second)) and len(second) == 6
    grey = media.VideoSource(video, max_frames=4, colour="grey")
    assert grey.expected_count == 4
    frames = list(grey)
    assert len(frames) == 4 and frames[0].shape == (40, 64)
    assert np.array_equal(frames[0], cv2.cvtColor(first[0], cv2.COLOR_BGR2GRAY))


def test_devices(monkeypatch, tmp_path):
    with pytest.raises(InputError, match=r"^camera device 97 cannot be opened \(/dev/video97\)$"):
        media.open_frames("97")
    # where devices are not wanted (SLAM), a number is a path like any other
    monkeypatch.chdir(tmp_path)
    with pytest.raises(InputError, match="^source not found: 97$"):
        media.open_frames("97", devices=False)
    assert media.is_device("0") and not media.is_device(str(tmp_path))
    assert media.is_device("/dev/null")          # a character device, like /dev/video0


class FakeCapture(object):
    """A device that fails every other read."""

    def __init__(self, device):
        self.reads = 0

    def isOpened(self):
        return True

    def set(self, prop, value):
        return True

    def get(self, prop):
        return {cv2.CAP_PROP_FPS: 0.0, cv2.CAP_PROP_FRAME_WIDTH: 64,
                cv2.CAP_PROP_FRAME_HEIGHT: 40}.get(prop, 0)

    def read(self):
        self.reads += 1
        return (True, picture(self.reads)) if self.reads % 2 == 0 else (False, None)

    def release(self):
        pass


def test_device_waits_for_frames(monkeypatch):
    monkeypatch.setattr(media.cv2, "VideoCapture", FakeCapture)
    waits = []
    source = media.open_frames("2", max_frames=3, colour="grey", wait=waits.append)
    assert isinstance(source, media.DeviceSource) and source.kind == "device"
    assert (source.fps, source.size, source.expected_count) == (30.0, (64, 40), 0)
    frames = list(source)
    assert len(frames) == 3 and len(waits) == 3 and frames[0].shape == (40, 64)


class UnpluggedCapture(FakeCapture):
    """A camera that delivers 4 frames, is unplugged (reads fail; the next 2 opens fail), then
    is back and delivers again."""
    opens = 0
    reads_total = 0

    def __init__(self, device):
        UnpluggedCapture.opens += 1
        self.open_ok = UnpluggedCapture.opens not in (2, 3)

    def isOpened(self):
        return self.open_ok

    def read(self):
        UnpluggedCapture.reads_total += 1
        n = UnpluggedCapture.reads_total
        if 5 <= n < 20 and UnpluggedCapture.opens == 1:
            return False, None                   # unplugged
        return True, picture(n)


def test_an_unplugged_device_is_reopened_and_the_frames_go_on(monkeypatch, capsys):
    """The CLI's device source survives an unplug: 10 frames come, with one warning for the
    outage, one line when frames are back, and waits that back off (0.5 s doubling)."""
    monkeypatch.setattr(media.cv2, "VideoCapture", UnpluggedCapture)
    UnpluggedCapture.opens, UnpluggedCapture.reads_total = 0, 0
    waits = []
    source = media.open_frames("0", max_frames=10, wait=waits.append)
    frames = list(source)
    assert len(frames) == 10 and frames[0].shape == (40, 64, 3)
    assert UnpluggedCapture.opens == 4                    # the first, two failed, one that works
    err = capsys.readouterr().err
    assert err.count("warning: camera device 0: no frame in 5 reads") == 1
    assert err.count("camera device 0: frames again") == 1
    assert [w for w in waits if w >= 0.5] == [0.5, 1.0, 2.0]    # back-off before each reopen


@pytest.mark.parametrize("case,words", [
    ("missing", ["source not found", "nope"]),
    ("empty_folder", ["image folder holds no images", "empty"]),
    ("empty_video", ["video is empty", "clip.mp4"]),
    ("fake_video", ["clip.mp4"]),
    ("max_frames", ["--max-frames must be >= 1, got 0"]),
])
def test_bad_sources(tmp_path, case, words):
    path = str(tmp_path / "nope")
    kwargs = {}
    if case == "empty_folder":
        path = str(tmp_path / "empty")
        os.makedirs(path)
    elif case in ("empty_video", "fake_video"):
        path = str(tmp_path / "clip.mp4")
        with open(path, "w") as handle:
            handle.write("" if case == "empty_video" else "not a video\n" * 30)
    elif case == "max_frames":
        path = str(tmp_path)
        kwargs = {"max_frames": 0}
    with pytest.raises(InputError) as info:
        media.open_frames(path, **kwargs)
    message = str(info.value)
    assert "\n" not in message
    for word in words:
        assert word in message


def test_bad_frames_in_a_folder(tmp_path):
    path = tmp_path / "bad"
    path.mkdir()
    cv2.imwrite(str(path / "0.png"), picture(1))
    cv2.imwrite(str(path / "1.png"), picture(2, size=(40, 65)))
    (path / "2.png").write_text("not a png")
    for colour in ("bgr", "grey"):
        frames = iter(media.open_frames(str(path), colour=colour))
        next(frames)
        with pytest.raises(InputError, match="1.png is 65x40, earlier frames are 64x40"):
            next(frames)
    os.remove(str(path / "1.png"))
    for colour in ("bgr", "grey"):
        frames = iter(media.open_frames(str(path), colour=colour))
        next(frames)
        with pytest.raises(InputError, match="^frame is not a readable image: .*2.png$"):
            next(frames)
    os.remove(str(path / "0.png"))                       # an unreadable first frame: at once
    with pytest.raises(InputError, match="^frame is not a readable image: .*2.png$"):
        media.open_frames(str(path), colour="grey")
