"""Reading images, masks, videos and image folders, with one-line InputErrors for bad files."""

import os
from typing import Iterator, List, Optional

import cv2
import numpy as np

from rescue_vslam.errors import InputError

IMAGE_EXTENSIONS = (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff", ".ppm", ".pgm", ".webp")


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


def decode_image(path: str, what: str = "image") -> np.ndarray:
    """The image file decoded unchanged (any depth/channels), or an InputError."""
    check_readable_file(path, what)
    image = cv2.imread(path, cv2.IMREAD_UNCHANGED)
    if image is None or image.size == 0:
        raise InputError("%s is not a readable image: %s" % (what, path))
    return image


def read_image(path: str) -> np.ndarray:
    """A colour frame from an image file, as BGR uint8."""
    return to_bgr8(decode_image(path, "image"))


def read_mask(path: str, width: int, height: int, resize: bool = False) -> np.ndarray:
    """An obstacle mask (non-zero = obstacle) for a frame of width x height, as uint8 2-D."""
    mask = decode_image(path, "mask")
    if mask.ndim == 3:
        mask = mask.max(axis=2)
    if mask.shape[:2] != (height, width):
        if not resize:
            raise InputError("mask %s is %dx%d but the frame is %dx%d (use --resize-mask to scale it)"
                             % (path, mask.shape[1], mask.shape[0], width, height))
        mask = cv2.resize(mask, (width, height), interpolation=cv2.INTER_NEAREST)
    return (mask != 0).astype(np.uint8)


def list_image_folder(path: str) -> List[str]:
    """The image files of a folder, sorted by name; an InputError when there are none."""
    if not os.path.isdir(path):
        raise InputError("image folder not found: %s" % path)
    files = sorted(os.path.join(path, name) for name in os.listdir(path)
                   if name.lower().endswith(IMAGE_EXTENSIONS))
    if not files:
        raise InputError("image folder holds no images: %s" % path)
    return files


class VideoSource:
    """Frames of a video file, checked on opening (exists, non-empty, decodes a first frame).

    ``frame_count`` is the container's claim (0 when unknown); a truncated file simply stops
    early, and ``frames_read`` tells how far it got.
    """

    def __init__(self, path: str, max_frames: Optional[int] = None):
        check_readable_file(path, "video")
        self.path = path
        self.capture = cv2.VideoCapture(path)
        if not self.capture.isOpened():
            raise InputError("not a readable video: %s" % path)
        ok, first = self.capture.read()
        if not ok or first is None:
            self.capture.release()
            raise InputError("video has no readable frame: %s" % path)
        self._first = first
        fps = self.capture.get(cv2.CAP_PROP_FPS)
        self.fps = float(fps) if fps and np.isfinite(fps) and 0 < fps < 1000 else 10.0
        count = int(self.capture.get(cv2.CAP_PROP_FRAME_COUNT) or 0)
        self.frame_count = max(count, 0)
        self.max_frames = max_frames
        self.frames_read = 0
        self.width = first.shape[1]
        self.height = first.shape[0]

    @property
    def expected_count(self) -> int:
        """Frames we expect to process: the container's count, capped by max_frames."""
        count = self.frame_count if self.frame_count > 0 else 0
        if self.max_frames is not None:
            count = min(count, self.max_frames) if count else self.max_frames
        return count

    def __iter__(self) -> Iterator[np.ndarray]:
        frame = self._first
        self._first = None
        while frame is not None:
            if self.max_frames is not None and self.frames_read >= self.max_frames:
                break
            self.frames_read += 1
            yield to_bgr8(frame)
            ok, frame = self.capture.read()
            if not ok:
                frame = None
        self.capture.release()

    def close(self) -> None:
        self.capture.release()
