"""Frame sources: a folder of images (sorted by name) or a video file; every frame grey,
all of one size, or an InputError naming the file."""

import os
from typing import Iterator, Optional, Tuple

import cv2
import numpy as np

from rescue_vslam.errors import InputError

IMAGE_EXTS = (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff", ".pgm", ".ppm")


class FrameSource:
    def __init__(self, path: str, max_frames: Optional[int] = None) -> None:
        if max_frames is not None and max_frames < 1:
            raise InputError("--max-frames must be >= 1, got %d" % max_frames)
        self.path = path
        self.max_frames = max_frames
        self.files = None  # type: Optional[List[str]]
        self.video_fps = None  # type: Optional[float]
        if os.path.isdir(path):
            files = sorted(f for f in os.listdir(path) if f.lower().endswith(IMAGE_EXTS))
            if not files:
                raise InputError("no images in folder: %s" % path)
            self.files = [os.path.join(path, f) for f in files]
            if max_frames is not None:
                self.files = self.files[:max_frames]
        elif os.path.isfile(path):
            cap = cv2.VideoCapture(path)
            ok = cap.isOpened()
            fps = cap.get(cv2.CAP_PROP_FPS) if ok else 0.0
            ok = ok and cap.read()[0]
            cap.release()
            if not ok:
                raise InputError("cannot read video (or it has no frames): %s" % path)
            self.video_fps = fps if fps and fps > 0 else None
        else:
            raise InputError("source not found: %s" % path)
        self.size = None  # type: Optional[Tuple[int, int]]
        first = next(iter(self.frames()))  # readable, and gives the size
        self.size = (first[1].shape[1], first[1].shape[0])

    @property
    def is_video(self) -> bool:
        return self.files is None

    def default_fps(self) -> float:
        return self.video_fps if self.is_video and self.video_fps else 10.0

    def _check(self, img: Optional[np.ndarray], name: str) -> np.ndarray:
        if img is None or img.size == 0:
            raise InputError("unreadable frame: %s" % name)
        if img.ndim == 3:
            img = cv2.cvtColor(img, cv2.COLOR_BGR2GRAY)
        size = (img.shape[1], img.shape[0])
        if self.size is not None and size != self.size:
            raise InputError("frame %s is %dx%d, earlier frames are %dx%d"
                             % (name, size[0], size[1], self.size[0], self.size[1]))
        return img

    def frames(self) -> Iterator[Tuple[int, np.ndarray]]:
        if self.files is not None:
            for i, f in enumerate(self.files):
                yield i, self._check(cv2.imread(f, cv2.IMREAD_GRAYSCALE), f)
            return
        cap = cv2.VideoCapture(self.path)
        try:
            i = 0
            while self.max_frames is None or i < self.max_frames:
                ok, img = cap.read()
                if not ok:
                    break
                yield i, self._check(img, "%s#%d" % (self.path, i))
                i += 1
        finally:
            cap.release()
