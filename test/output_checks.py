"""Checks of written outputs shared by the pytest tests and the rostest nodes in test/ros/
(which put this folder on their path): synthetic camera-like frames, the frames a video file
plays, a CSV file's text, header and rows."""

import csv
import os

import cv2
import numpy as np


def textured(width, height, index, seed=0):
    """A frame that compresses like a camera's (blurred noise), moved and numbered per frame."""
    rng = np.random.default_rng(seed)
    base = cv2.GaussianBlur(rng.integers(0, 255, (height, width, 3), dtype=np.uint8), (7, 7), 2)
    frame = np.roll(base, index * 5, axis=1).copy()
    cv2.putText(frame, str(index), (20, height // 2), cv2.FONT_HERSHEY_SIMPLEX, 2,
                (255, 255, 255), 4)
    return frame


def video_frames(path):
    """(frames that decode, (width, height) of the first) of a video file; FFmpeg's warnings
    about a killed file's last cluster are silenced."""
    os.environ.setdefault("OPENCV_FFMPEG_LOGLEVEL", "-8")
    capture = cv2.VideoCapture(path, cv2.CAP_FFMPEG)
    count, size = 0, None
    while capture.isOpened():
        ok, frame = capture.read()
        if not ok:
            break
        size = size or (frame.shape[1], frame.shape[0])
        count += 1
    capture.release()
    return count, size


def read_csv(path):
    """(text, header, rows) of a CSV file."""
    with open(path, newline="") as handle:
        text = handle.read()
    rows = list(csv.reader(text.splitlines()))
    return text, rows[0], rows[1:]
