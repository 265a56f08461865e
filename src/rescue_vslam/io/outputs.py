"""The files a run leaves (docs/interfaces.md §4), written so that nothing is left half-written:
images and whole files go to a temporary name and are renamed into place; the CSV gets one
write + flush per frame; the video is renamed into place when it is closed."""

import csv
import io
import os
import tempfile
from typing import Iterable, List, Optional, Sequence

import cv2
import numpy as np

from rescue_vslam.errors import InputError

CSV_HEADER = ["frame", "rank", "sector", "cx", "cy", "confidence", "score", "path_len_cells",
              "pixel_dist", "target_row", "target_col"]
TOP_N = 5
REFERENCE_FRACTIONS = (0.0, 0.25, 0.5, 0.75, 1.0)
REFERENCE_FILES = ("sector_map.png", "navigation_map.png", "cost_heatmap.png", "cost_surface.png")


def check_output_dir(path: str) -> str:
    """The path, unless something that is not a folder stands there (an InputError): for a
    check before a run that makes the folder only at its end."""
    if os.path.exists(path) and not os.path.isdir(path):
        raise InputError("output path is not a folder: %s" % path)
    return path


def ensure_dir(path: str) -> str:
    check_output_dir(path)
    try:
        os.makedirs(path, exist_ok=True)
    except OSError as exc:
        raise InputError("cannot create output folder %s (%s)" % (path, exc.strerror or exc))
    if not os.access(path, os.W_OK):
        raise InputError("output folder not writable: %s" % path)
    return path


def _umask_mode() -> int:
    umask = os.umask(0)
    os.umask(umask)
    return 0o666 & ~umask


def atomic_write_bytes(path: str, data: bytes, durable: bool = False) -> None:
    """Write ``data`` to ``path`` via a temporary file in the same folder and a rename (with
    the usual file mode: mkstemp alone would leave it 0600). ``durable``: the file fsync'd
    before the rename and the folder after it."""
    folder = os.path.dirname(os.path.abspath(path))
    handle, tmp = tempfile.mkstemp(prefix="." + os.path.basename(path) + ".", dir=folder)
    try:
        with os.fdopen(handle, "wb") as out:
            out.write(data)
            if durable:
                out.flush()
                os.fsync(out.fileno())
        os.chmod(tmp, _umask_mode())
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    if durable:
        _fsync_folder(folder)


def _fsync_folder(folder: str) -> None:
    """The folder's entries on disk (so a rename into it survives a power loss); best effort
    where a file system cannot sync a folder."""
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def atomic_write_image(path: str, image: np.ndarray) -> None:
    ext = os.path.splitext(path)[1] or ".png"
    ok, encoded = cv2.imencode(ext, image)
    if not ok:
        raise RuntimeError("OpenCV could not encode %s" % path)
    atomic_write_bytes(path, encoded.tobytes())


def _fmt(value: float, digits: int) -> str:
    return ("%%.%df" % digits) % value


def csv_rows(frame_index: int, plan, top: int = TOP_N) -> List[List[str]]:
    """The CSV rows of one frame (a FramePlan): its top ``top`` persons by rank."""
    rows = []
    for person in plan.ranked[:top]:
        det = person.detection
        length = person.path_length
        row, col = person.cell
        rows.append([str(frame_index), str(person.rank), person.sector, _fmt(det.cx, 1),
                     _fmt(det.cy, 1), _fmt(det.confidence, 4), _fmt(person.score, 4),
                     "" if length is None else _fmt(length, 3),
                     _fmt(person.pixel_distance, 1), str(row), str(col)])
    return rows


def csv_text(rows: Iterable[Sequence[str]]) -> str:
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    for row in rows:
        writer.writerow(row)
    return buffer.getvalue()


def write_recommendations_csv(path: str, frames: Iterable) -> None:
    """A whole CSV at once (image mode): ``frames`` yields (frame_index, plan)."""
    rows = [CSV_HEADER]
    for frame_index, plan in frames:
        rows.extend(csv_rows(frame_index, plan))
    atomic_write_bytes(path, csv_text(rows).encode())


class RecommendationCsv:
    """recommendations.csv written frame by frame: each frame's rows in one write + flush, so
    an interrupted run keeps every frame it finished and no partial row."""

    def __init__(self, path: str):
        self.path = path
        self.handle = open(path, "w", newline="")
        self.handle.write(csv_text([CSV_HEADER]))
        self.handle.flush()

    def write_frame(self, frame_index: int, plan) -> None:
        rows = csv_rows(frame_index, plan)
        if rows:
            self.handle.write(csv_text(rows))
            self.handle.flush()

    def close(self) -> None:
        if not self.handle.closed:
            self.handle.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


class AnnotatedVideo:
    """An MP4 (mp4v) written to ``<path>.part`` and renamed to ``path`` on close; frames are
    sized by the first one."""

    def __init__(self, path: str, fps: float):
        self.path = path
        self.part = path + ".part.mp4"
        self.fps = fps
        self.writer = None
        self.frames = 0

    def write(self, image: np.ndarray) -> None:
        if self.writer is None:
            height, width = image.shape[:2]
            self.writer = cv2.VideoWriter(self.part, cv2.VideoWriter_fourcc(*"mp4v"),
                                          self.fps, (width, height))
            if not self.writer.isOpened():
                raise InputError("cannot write video %s" % self.path)
        self.writer.write(image)
        self.frames += 1

    def close(self) -> None:
        if self.writer is not None:
            self.writer.release()
            self.writer = None
            os.replace(self.part, self.path)


def reference_indices(count: int) -> List[int]:
    """Frames at 0, 25, 50, 75 and 100 % of ``count`` processed frames: round(p*(count-1)),
    without repeats."""
    if count <= 0:
        return []
    seen = []
    for fraction in REFERENCE_FRACTIONS:
        index = int(round(fraction * (count - 1)))
        if index not in seen:
            seen.append(index)
    return seen


def reference_folder(out_dir: str, frame_index: int) -> str:
    return os.path.join(out_dir, "reference", "frame_%06d" % frame_index)


def write_frame_artefacts(folder: str, frame_bgr: np.ndarray, plan, grid_rows: int = 3,
                          grid_cols: int = 3, frame_index: Optional[int] = None) -> List[str]:
    """The four PNGs of one frame (sector map, navigation map, heatmap, surface) in ``folder``."""
    from rescue_vslam.viz.overlays import draw_navigation_overlay, draw_sector_overlay
    from rescue_vslam.viz.cost_plots import save_cost_heatmap, save_cost_surface
    ensure_dir(folder)
    paths = [os.path.join(folder, name) for name in REFERENCE_FILES]
    atomic_write_image(paths[0], draw_sector_overlay(frame_bgr, plan, grid_rows, grid_cols))
    atomic_write_image(paths[1], draw_navigation_overlay(frame_bgr, plan))
    title = "" if frame_index is None else " (frame %d)" % frame_index
    save_cost_heatmap(paths[2], plan, title=title)
    save_cost_surface(paths[3], plan, title=title)
    return paths


def write_reference_frame(out_dir: str, frame_index: int, frame_bgr: np.ndarray, plan,
                          grid_rows: int = 3, grid_cols: int = 3) -> List[str]:
    return write_frame_artefacts(reference_folder(out_dir, frame_index), frame_bgr, plan,
                                 grid_rows, grid_cols, frame_index)
