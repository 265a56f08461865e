"""Frames in: image files, masks, and the frame sources every mode reads (a folder of images
sorted by name, a video file, a V4L2 device), with one-line InputErrors that name the file.

``open_frames(source)`` picks the kind from the source (a device index or ``/dev/videoN``, a
folder, else a video file); each kind also works alone (video mode opens a ``VideoSource``).
Every source gives its frames as BGR uint8 (``colour="bgr"``) or as one grey uint8 channel
(``colour="grey"``, what SLAM tracks), all of the first frame's size, and tells its ``fps``,
``size`` and ``expected_count`` (0 when unknown). Folders and video files can be iterated
again (a looping camera); each pass starts at the first frame.
"""

import os
import stat
import time
from typing import Callable, Iterator, List, Optional, Tuple, Union

import cv2
import numpy as np

from rescue_vslam.errors import InputError

IMAGE_EXTENSIONS = (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff", ".ppm", ".pgm", ".webp")
COLOURS = ("bgr", "grey")
FOLDER_FPS = 10.0     # an image folder has no frame rate of its own
DEVICE_FPS = 30.0     # a device that does not report one
VIDEO_FPS = 10.0      # a video file whose container claims none (or nonsense)
FFMPEG_LOGLEVEL = "-8"  # AV_LOG_QUIET: our own one-line errors say what is wrong


def quiet_ffmpeg() -> None:
    """FFmpeg's own log lines off (unless the user set OPENCV_FFMPEG_LOGLEVEL): OpenCV reads the
    variable at each open, so a bad file gives our one-line error alone (docs/experiments.md,
    2026-12-16). Files are opened with the FFmpeg backend only (``open_video``): letting OpenCV
    try each backend in turn logs a warning per backend (GStreamer's among them)."""
    os.environ.setdefault("OPENCV_FFMPEG_LOGLEVEL", FFMPEG_LOGLEVEL)


def open_video(path: str) -> "cv2.VideoCapture":
    """A capture of a video file through FFmpeg alone, quietly (see quiet_ffmpeg)."""
    quiet_ffmpeg()
    return cv2.VideoCapture(path, cv2.CAP_FFMPEG)


def check_readable_file(path: str, what: str) -> str:
    """The path if it is a non-empty readable file, else an InputError naming it."""
    if not os.path.exists(path):
        raise InputError("%s not found: %s" % (what, path))
    if not os.path.isfile(path):
        raise InputError("%s is not a file: %s" % (what, path))
    if not os.access(path, os.R_OK):
        raise InputError("%s unreadable (permission denied): %s" % (what, path))
    if os.path.getsize(path) == 0:
        raise InputError("%s is empty: %s" % (what, path))
    return path


def to_bgr8(image: np.ndarray) -> np.ndarray:
    """Any decoded image as 8-bit, 3-channel BGR (grey and BGRA converted, 16-bit scaled)."""
    if image.dtype != np.uint8:
        top = float(image.max()) if image.size else 0.0
        scale = 255.0 / top if top > 0 else 1.0
        image = np.clip(image.astype(np.float64) * scale, 0, 255).astype(np.uint8)
    if image.ndim == 2:
        return cv2.cvtColor(image, cv2.COLOR_GRAY2BGR)
    if image.shape[2] == 1:
        return cv2.cvtColor(image[:, :, 0], cv2.COLOR_GRAY2BGR)
    if image.shape[2] == 4:
        return cv2.cvtColor(image, cv2.COLOR_BGRA2BGR)
    return image


def to_grey8(image: np.ndarray) -> np.ndarray:
    """A decoded 8-bit frame (BGR, BGRA or grey) as one grey channel."""
    if image.ndim == 2:
        return image
    if image.shape[2] == 1:
        return image[:, :, 0]
    if image.shape[2] == 4:
        return cv2.cvtColor(image, cv2.COLOR_BGRA2GRAY)
    return cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)


def _decode(path: str, what: str, flags: int) -> np.ndarray:
    check_readable_file(path, what)
    image = cv2.imread(path, flags)
    if image is None or image.size == 0:
        raise InputError("%s is not a readable image: %s" % (what, path))
    return image


def decode_image(path: str, what: str = "image") -> np.ndarray:
    """The image file decoded unchanged (any depth/channels), or an InputError."""
    return _decode(path, what, cv2.IMREAD_UNCHANGED)


def read_image(path: str) -> np.ndarray:
    """A colour frame from an image file, as BGR uint8."""
    return to_bgr8(decode_image(path, "image"))


def read_mask(path: str, width: int, height: int, resize: bool = False) -> np.ndarray:
    """An obstacle mask for a frame of width x height, as uint8 2-D (1 = obstacle), by the mask
    rule of rescue_vslam.planning.occupancy: a non-zero colour that is opaque (alpha is
    transparency; grey, grey+alpha, colour and colour+alpha files, 8 or 16 bits)."""
    from rescue_vslam.planning.occupancy import fit_mask
    mask = decode_image(path, "mask")
    try:
        obstacles, problem = fit_mask(mask, width, height, resize)
    except ValueError as exc:
        raise InputError("mask %s: %s" % (path, exc))
    if problem is not None:
        raise InputError("mask %s is %dx%d but the frame is %dx%d (use --resize-mask to scale it)"
                         % (path, mask.shape[1], mask.shape[0], width, height))
    return obstacles.astype(np.uint8)


def list_image_folder(path: str) -> List[str]:
    """The image files of a folder, sorted by name; an InputError when there are none."""
    if not os.path.isdir(path):
        raise InputError("image folder not found: %s" % path)
    files = sorted(os.path.join(path, name) for name in os.listdir(path)
                   if name.lower().endswith(IMAGE_EXTENSIONS))
    if not files:
        raise InputError("image folder holds no images: %s" % path)
    return files


class FrameSource(object):
    """What every source has: ``path``, ``colour``, ``max_frames`` (None: all), ``fps``,
    ``width`` x ``height`` (the first frame's), ``expected_count``; iterating gives the frames,
    ``frames()`` the (index, frame) pairs."""

    kind = ""

    def __init__(self, path: str, max_frames: Optional[int], colour: str) -> None:
        if max_frames is not None and max_frames < 1:
            raise InputError("--max-frames must be >= 1, got %d" % max_frames)
        if colour not in COLOURS:
            raise ValueError("colour must be one of %s, got %r" % (COLOURS, colour))
        self.path = path
        self.max_frames = max_frames
        self.colour = colour
        self.fps = 0.0
        self.width = 0
        self.height = 0

    @property
    def size(self) -> Tuple[int, int]:
        return self.width, self.height

    @property
    def expected_count(self) -> int:
        """Frames this source is expected to give (0 when unknown)."""
        return 0

    def __iter__(self) -> Iterator[np.ndarray]:
        raise NotImplementedError

    def frames(self) -> Iterator[Tuple[int, np.ndarray]]:
        return enumerate(self)

    def close(self) -> None:
        pass

    def _convert(self, image: np.ndarray) -> np.ndarray:
        return to_grey8(image) if self.colour == "grey" else to_bgr8(image)

    def _checked(self, image: np.ndarray, name: str) -> np.ndarray:
        height, width = image.shape[:2]
        if (width, height) != (self.width, self.height):
            raise InputError("frame %s is %dx%d, earlier frames are %dx%d"
                             % (name, width, height, self.width, self.height))
        return image


class ImageFolderSource(FrameSource):
    """The images of a folder (IMAGE_EXTENSIONS), sorted by name, at ``fps`` (default 10)."""

    kind = "folder"

    def __init__(self, path: str, max_frames: Optional[int] = None, colour: str = "bgr",
                 fps: float = FOLDER_FPS) -> None:
        super(ImageFolderSource, self).__init__(path, max_frames, colour)
        self.files = list_image_folder(path)[:max_frames]
        self.fps = float(fps)
        first = self._read(self.files[0])
        self.height, self.width = first.shape[:2]

    @property
    def expected_count(self) -> int:
        return len(self.files)

    def _read(self, path: str) -> np.ndarray:
        if self.colour == "grey":   # decoded straight to grey, as OpenCV's codecs do it
            return _decode(path, "frame", cv2.IMREAD_GRAYSCALE)
        return to_bgr8(_decode(path, "frame", cv2.IMREAD_UNCHANGED))

    def __iter__(self) -> Iterator[np.ndarray]:
        for path in self.files:
            yield self._checked(self._read(path), path)


class VideoSource(FrameSource):
    """Frames of a video file, checked on opening (exists, non-empty, decodes a first frame).

    ``frame_count`` is the container's claim (0 when unknown); a truncated file simply stops
    early, and ``frames_read`` tells how far the last pass got.
    """

    kind = "video"

    def __init__(self, path: str, max_frames: Optional[int] = None, colour: str = "bgr") -> None:
        super(VideoSource, self).__init__(path, max_frames, colour)
        check_readable_file(path, "video")
        self.capture = open_video(path)
        if not self.capture.isOpened():
            raise InputError("not a readable video: %s" % path)
        ok, first = self.capture.read()
        if not ok or first is None:
            self.capture.release()
            raise InputError("video has no readable frame: %s" % path)
        self._first = first
        fps = self.capture.get(cv2.CAP_PROP_FPS)
        self.fps = float(fps) if fps and np.isfinite(fps) and 0 < fps < 1000 else VIDEO_FPS
        count = int(self.capture.get(cv2.CAP_PROP_FRAME_COUNT) or 0)
        self.frame_count = max(count, 0)
        self.frames_read = 0
        self.height, self.width = first.shape[:2]

    @property
    def expected_count(self) -> int:
        """Frames we expect to process: the container's count, capped by max_frames."""
        count = self.frame_count if self.frame_count > 0 else 0
        if self.max_frames is not None:
            count = min(count, self.max_frames) if count else self.max_frames
        return count

    def _start(self):
        """The capture and its first frame: the ones read on opening, then a fresh capture
        for each further pass."""
        if self._first is not None:
            first, self._first = self._first, None
            return self.capture, first
        self.capture = open_video(self.path)
        ok, first = self.capture.read() if self.capture.isOpened() else (False, None)
        return self.capture, first if ok else None

    def __iter__(self) -> Iterator[np.ndarray]:
        capture, frame = self._start()
        self.frames_read = 0
        try:
            while frame is not None:
                if self.max_frames is not None and self.frames_read >= self.max_frames:
                    break
                name = "%s#%d" % (self.path, self.frames_read)
                self.frames_read += 1
                yield self._checked(self._convert(frame), name)
                ok, frame = capture.read()
                if not ok:
                    frame = None
        finally:
            capture.release()

    def close(self) -> None:
        self.capture.release()


class DeviceSource(FrameSource):
    """A live V4L2 camera (an index, or a /dev/videoN path), at its own fps (30 when it reports
    none), through :class:`~rescue_vslam.io.device.ReopeningDevice`: it never ends by itself
    before ``max_frames``, and an unplugged camera is reopened with back-off until it delivers
    again (said once per outage on stderr, or to ``warn``). ``wait(seconds)`` is how it waits
    between reads that failed and between reopens (default: sleep). The size is that of the
    first frame delivered (asked for with ``width``/``height`` when non-zero); a camera that
    comes back at another size is an InputError, as any source whose frames change size."""

    kind = "device"

    def __init__(self, device: Union[int, str], max_frames: Optional[int] = None,
                 colour: str = "bgr", width: int = 0, height: int = 0,
                 wait: Optional[Callable[[float], None]] = None,
                 warn: Optional[Callable[[str], None]] = None) -> None:
        from rescue_vslam.io.device import ReopeningDevice
        super(DeviceSource, self).__init__(str(device), max_frames, colour)
        say = warn or _say

        def waiting(seconds: float) -> bool:
            (wait or time.sleep)(seconds)
            return False                       # the CLI stops by its signals, not by a flag
        try:
            self.device = ReopeningDevice(device, width, height, warn=say,
                                          info=warn or _tell, wait=waiting)
        except InputError:
            if isinstance(device, int):
                raise InputError("camera device %d cannot be opened (/dev/video%d)"
                                 % (device, device))
            raise InputError("camera device cannot be opened: %s" % device)
        self.fps = self.device.fps if self.device.fps else DEVICE_FPS
        self.width = int(self.device.prop(cv2.CAP_PROP_FRAME_WIDTH))
        self.height = int(self.device.prop(cv2.CAP_PROP_FRAME_HEIGHT))
        self._sized = False

    def __iter__(self) -> Iterator[np.ndarray]:
        count = 0
        if self.max_frames is not None and self.max_frames <= 0:
            return
        for frame in self.device:
            frame = self._convert(frame)
            if not self._sized:
                self.height, self.width = frame.shape[:2]
                self._sized = True
            count += 1
            yield self._checked(frame, "%s#%d" % (self.path, count - 1))
            if self.max_frames is not None and count >= self.max_frames:
                return

    def close(self) -> None:
        self.device.close()


def _say(text: str) -> None:
    import sys
    print("warning: " + text, file=sys.stderr)


def _tell(text: str) -> None:
    import sys
    print(text, file=sys.stderr)


def is_device(source: str) -> bool:
    """A device index ("0") or a character device (/dev/video0)."""
    if source.isdigit():
        return True
    try:
        return stat.S_ISCHR(os.stat(source).st_mode)
    except OSError:
        return False


def open_frames(source: str, max_frames: Optional[int] = None, colour: str = "bgr",
                devices: bool = True, width: int = 0, height: int = 0,
                wait: Optional[Callable[[float], None]] = None) -> FrameSource:
    """The frames of ``source``: a V4L2 device (an index or /dev/videoN, unless ``devices`` is
    false), a folder of images (sorted by name), else a video file. ``width``, ``height`` and
    ``wait`` concern devices only (see DeviceSource)."""
    text = str(source).strip()
    if devices and is_device(text):
        return DeviceSource(int(text) if text.isdigit() else text, max_frames, colour,
                            width, height, wait)
    path = os.path.expanduser(text)
    if os.path.isdir(path):
        return ImageFolderSource(path, max_frames, colour)
    if not os.path.exists(path):
        raise InputError("source not found: %s" % path)
    return VideoSource(path, max_frames, colour)
