"""The files a run leaves (docs/interfaces.md §4), written so that nothing is lost or left
half-written:

- images and whole files go to a temporary name, are fsync'd and renamed into place;
- ``recommendations.csv`` gets one write per frame (cut back to the last whole frame when a write
  fails, e.g. a full disk) and an fsync every few seconds;
- the video is written crash-safe (:class:`AnnotatedVideo`: Matroska while running, which a
  killed process leaves playable up to its last seconds; ``annotated.mp4`` at a clean end);
- :class:`OutputDir` refuses a folder that holds an earlier run's outputs, unless told to
  overwrite: then those are moved aside into ``.previous/`` when the new run starts writing and
  deleted when it ends (a run killed outright leaves them there, whole).
"""

import csv
import errno
import io
import os
import re
import shutil
import subprocess
import tempfile
import time
from typing import Callable, Dict, Iterable, List, Optional, Sequence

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


# what a run of any mode leaves in its folder (docs/interfaces.md §4, §6, §7)
OUTPUT_FILES = frozenset(REFERENCE_FILES + (
    "recommendations.csv", "annotated.mp4", "annotated" + ".mkv",
    "trajectory_tum.txt", "keyframes_tum.txt", "map_points.ply", "trajectory.png",
    "survivors.csv", "mission_map.png", "world_map.pgm", "world_map.yaml", "rescue_plan.csv"))
OUTPUT_FOLDERS = frozenset(("reference",))
_SEGMENT = re.compile(r"^annotated-\d{3}\.(mp4|mkv)$")
_DEBRIS = re.compile(r"^\.(%s)\..+" % "|".join(re.escape(n) for n in sorted(OUTPUT_FILES)))
PREVIOUS = ".previous"


def is_output_name(name: str) -> bool:
    return name in OUTPUT_FILES or name in OUTPUT_FOLDERS or bool(_SEGMENT.match(name))


def run_outputs(folder: str) -> List[str]:
    """The names in ``folder`` that a run of some mode wrote (sorted); [] for a missing folder."""
    try:
        names = os.listdir(folder)
    except OSError:
        return []
    return sorted(n for n in names if is_output_name(n))


def _inside(path: str, folder: str) -> bool:
    return path == folder or path.startswith(folder.rstrip(os.sep) + os.sep)


def _probe_writable(path: str) -> None:
    """Make ``path`` (and missing parents), write a file in it, then undo all that: an OSError
    when it cannot be done."""
    made = []
    probe = path
    while not os.path.exists(probe):
        made.append(probe)
        parent = os.path.dirname(probe)
        if parent == probe:
            break
        probe = parent
    try:
        for folder in reversed(made):
            os.mkdir(folder)
        handle, tmp = tempfile.mkstemp(prefix=".rescue-probe-", dir=path)
        os.close(handle)
        os.unlink(tmp)
    finally:
        for folder in made:
            try:
                os.rmdir(folder)
            except OSError:
                pass


class OutputDir:
    """A run's output folder, checked before the run (docs/interfaces.md §4): not a file, not
    the source (nor inside a source folder), writable, and holding no earlier run's outputs
    unless ``overwrite``. Nothing is made on disk until :meth:`begin` (called when the run
    writes its first file): it makes the folder and, with ``overwrite``, moves the earlier
    outputs into ``.previous/``; :meth:`end` (when the run ends, however) deletes that. So the
    earlier run is replaced only by a run that writes, and a run killed outright leaves the
    earlier one whole in ``.previous/``."""

    def __init__(self, path: str, overwrite: bool = False, inputs: Sequence[str] = ()):
        self.path = path
        self.overwrite = overwrite
        self.begun = False
        check_output_dir(path)
        real = os.path.realpath(path)
        for source in inputs:
            if not source:
                continue
            source_real = os.path.realpath(source)
            if real == source_real:
                raise InputError("output folder %s is the source %s; choose another --out"
                                 % (path, source))
            if os.path.isdir(source_real) and _inside(real, source_real):
                raise InputError("output folder %s is inside the source folder %s; choose "
                                 "another --out" % (path, source))
            if (os.path.dirname(source_real) == real
                    and is_output_name(os.path.basename(source_real))):
                raise InputError("input %s is an output of folder %s; choose another --out"
                                 % (source, path))
        try:
            _probe_writable(path)
        except OSError as exc:
            raise InputError("cannot write in output folder %s (%s)"
                             % (path, exc.strerror or exc))
        found = run_outputs(path)
        if found and not overwrite:
            shown = ", ".join(found[:4]) + (", ..." if len(found) > 4 else "")
            raise InputError("output folder %s already holds a run's outputs (%s); pass "
                             "--overwrite to replace them, or choose another --out"
                             % (path, shown))

    @property
    def previous(self) -> str:
        return os.path.join(self.path, PREVIOUS)

    def begin(self) -> str:
        """Make the folder; with ``overwrite``, move the earlier outputs (and the debris of an
        interrupted write) into .previous/. Returns the folder."""
        if self.begun:
            return self.path
        ensure_dir(self.path)
        names = [n for n in os.listdir(self.path) if is_output_name(n) or _DEBRIS.match(n)]
        if names and self.overwrite:
            shutil.rmtree(self.previous, ignore_errors=True)   # a run killed before this one
            os.mkdir(self.previous)
            for name in names:
                os.replace(os.path.join(self.path, name), os.path.join(self.previous, name))
            _fsync(self.path)
        self.begun = True
        return self.path

    def end(self) -> None:
        """The run is over (done, failed or interrupted): the earlier outputs go."""
        if self.begun and os.path.isdir(self.previous):
            shutil.rmtree(self.previous, ignore_errors=True)

    def saved(self) -> str:
        """What the folder holds now, for a message: "recommendations.csv (frames 0-41),
        annotated.mkv, ..." ("nothing" when empty)."""
        return describe_saved(self.path)


def as_output_dir(out_dir) -> "OutputDir":
    """``out_dir`` as an OutputDir: the CLI passes one (checked, maybe refusing); a plain path
    from library callers (benchmarks, tests) replaces what is there."""
    return out_dir if isinstance(out_dir, OutputDir) else OutputDir(out_dir, overwrite=True)


RUN_FOLDER_FORMAT = "%Y%m%d-%H%M%S"
LATEST = "latest"


def new_run_folder(out_dir: str, now: Optional[float] = None) -> str:
    """A new folder ``<out_dir>/<YYYYmmdd-HHMMSS>/`` (local time; ``-1``, ``-2`` … appended when
    that exists), made exclusively, so that a run never writes into an earlier run's folder."""
    ensure_dir(out_dir)
    stamp = time.strftime(RUN_FOLDER_FORMAT, time.localtime(time.time() if now is None else now))
    for attempt in range(1000):
        path = os.path.join(out_dir, stamp if attempt == 0 else "%s-%d" % (stamp, attempt))
        try:
            os.mkdir(path)
        except FileExistsError:
            continue
        except OSError as exc:
            raise InputError("cannot create run folder %s (%s)" % (path, exc.strerror or exc))
        _fsync(out_dir)
        return path
    raise InputError("no free run folder name for %s in %s" % (stamp, out_dir))


def point_latest(out_dir: str, run_folder: str) -> Optional[str]:
    """``<out_dir>/latest`` -> the run folder (a relative symlink, replaced atomically); None,
    or why not (a file system without symlinks: the run folder is printed anyway)."""
    link = os.path.join(out_dir, LATEST)
    tmp = os.path.join(out_dir, ".%s.%d" % (LATEST, os.getpid()))
    try:
        if os.path.lexists(tmp):
            os.unlink(tmp)
        os.symlink(os.path.basename(os.path.normpath(run_folder)), tmp)
        os.replace(tmp, link)
        _fsync(out_dir)
        return None
    except OSError as exc:
        if os.path.lexists(tmp):
            try:
                os.unlink(tmp)
            except OSError:
                pass
        return str(exc.strerror or exc)


def _csv_frames(path: str) -> str:
    try:
        with open(path, "rb") as handle:
            lines = handle.read().decode(errors="replace").splitlines()
    except OSError:
        return ""
    frames = [line.split(",", 1)[0] for line in lines[1:] if line]
    return " (frames %s-%s)" % (frames[0], frames[-1]) if frames else " (header only)"


def describe_saved(folder: str) -> str:
    parts = []
    for name in run_outputs(folder):
        path = os.path.join(folder, name)
        if name.endswith(".csv"):
            parts.append(name + _csv_frames(path))
        elif os.path.isdir(path):
            parts.append("%s/ (%d)" % (name, len(os.listdir(path))))
        else:
            parts.append(name)
    return ", ".join(parts) or "nothing"


def _umask_mode() -> int:
    umask = os.umask(0)
    os.umask(umask)
    return 0o666 & ~umask


def atomic_write_bytes(path: str, data: bytes, durable: bool = True) -> None:
    """Write ``data`` to ``path`` via a temporary file in the same folder and a rename (with
    the usual file mode: mkstemp alone would leave it 0600). ``durable`` (the default): the
    file fsync'd before the rename and the folder after it, so that a power loss leaves the
    old file or the new one, whole."""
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
        _fsync(folder)


def _fsync(path: str) -> None:
    """A file's or a folder's entries on disk, best effort: a folder so that a rename into it
    survives a power loss (where the file system can sync a folder), a file that another
    library (FFmpeg) writes (its dirty pages are flushed whichever descriptor asks)."""
    try:
        fd = os.open(path, os.O_RDONLY)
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


SYNC_EVERY_S = 5.0    # a running CSV or video is fsync'd this often (power loss: at most this lost)


def _write_all(fd: int, data: bytes) -> None:
    view = memoryview(data)
    while view:
        done = os.write(fd, view)
        view = view[done:]


class RecommendationCsv:
    """recommendations.csv written frame by frame: each frame's rows in one ``write`` (no
    user-space buffer), so an interrupted or killed run keeps every frame it finished. A write
    that fails (a full disk) is cut back to the last whole frame before the error goes on, so the
    file never ends in a partial row. fsync'd every ``sync_every_s`` and at ``close``.

    The file is created, never opened over an earlier one (O_EXCL): :class:`OutputDir` moves
    an earlier run's files aside first."""

    def __init__(self, path: str, sync_every_s: float = SYNC_EVERY_S):
        self.path = path
        self.sync_every_s = sync_every_s
        self.fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, _umask_mode())
        self.size = 0
        self.last_frame = None      # the last frame with rows written
        self.frames = 0             # frames written (with or without rows)
        self.synced = time.monotonic()
        self._append(csv_text([CSV_HEADER]).encode())

    def _append(self, data: bytes) -> None:
        try:
            _write_all(self.fd, data)
        except OSError as exc:
            try:
                os.ftruncate(self.fd, self.size)
                os.lseek(self.fd, self.size, os.SEEK_SET)
            except OSError:
                pass
            if exc.filename is None:
                raise OSError(exc.errno, exc.strerror, self.path) from exc
            raise
        self.size += len(data)
        if self.sync_every_s >= 0 and time.monotonic() - self.synced >= self.sync_every_s:
            self.sync()

    def sync(self) -> None:
        try:
            os.fsync(self.fd)
        except OSError:
            pass
        self.synced = time.monotonic()

    @property
    def closed(self) -> bool:
        return self.fd is None

    def write_frame(self, frame_index: int, plan) -> None:
        rows = csv_rows(frame_index, plan)
        if rows:
            self._append(csv_text(rows).encode())
            self.last_frame = frame_index
        self.frames += 1

    def close(self) -> None:
        if self.fd is not None:
            fd, self.fd = self.fd, None
            try:
                os.fsync(fd)
            except OSError:
                pass
            os.close(fd)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


VIDEO_FOURCC = "mp4v"
RECORDING_EXT = ".mkv"


def segment_path(path: str, index: int, ext: Optional[str] = None) -> str:
    """Segment ``index`` of the video ``path``: ``annotated.mp4``, ``annotated-001.mp4`` …
    (``ext``: another extension, e.g. the Matroska file being recorded)."""
    stem, own = os.path.splitext(path)
    return (stem if index == 0 else "%s-%03d" % (stem, index)) + (own if ext is None else ext)


def remux(source: str, target: str, timeout: float = 600.0) -> Optional[str]:
    """``source`` copied into an MP4 at ``target`` by the ffmpeg program (no re-encoding),
    fsync'd, renamed into place; returns None, or why it could not (``target`` untouched)."""
    ffmpeg = shutil.which("ffmpeg")
    if ffmpeg is None:
        return "no ffmpeg program"
    folder = os.path.dirname(os.path.abspath(target))
    handle, tmp = tempfile.mkstemp(prefix="." + os.path.basename(target) + ".", dir=folder)
    os.close(handle)
    try:
        proc = subprocess.run([ffmpeg, "-nostdin", "-hide_banner", "-loglevel", "error", "-y",
                               "-i", source, "-map", "0:v", "-c", "copy", "-f", "mp4", tmp],
                              stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                              stderr=subprocess.PIPE, timeout=timeout)
        if proc.returncode != 0:
            lines = proc.stderr.decode(errors="replace").strip().splitlines()
            return "ffmpeg failed (%s)" % (lines[-1] if lines else "exit %d" % proc.returncode)
        _fsync(tmp)
        os.chmod(tmp, _umask_mode())
        os.replace(tmp, target)
        _fsync(folder)
        return None
    except (OSError, subprocess.SubprocessError) as exc:
        return str(exc)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


class AnnotatedVideo:
    """The annotated video, crash-safe. While running, frames go into ``annotated.mkv``
    (mp4v in Matroska through FFmpeg), which a process killed at any moment leaves playable up
    to its last seconds (docs/experiments.md, 2026-12-16); it is fsync'd every
    ``sync_every_s``. ``close`` turns it into ``annotated.mp4`` (remuxed by ffmpeg, no
    re-encoding, fsync'd, renamed into place) and removes the .mkv; where that fails the .mkv
    stays, playable, and ``warn`` says why.

    Frames are sized by the first one; a frame of another size closes the segment and starts
    the next, ``annotated-001.mp4`` … (``segments``: one dict per segment with ``path``, the
    file that holds it now, ``frames`` and ``size``), so that no frame is dropped."""

    def __init__(self, path: str, fps: float, sync_every_s: float = SYNC_EVERY_S,
                 warn: Optional[Callable[[str], None]] = None):
        self.path = path
        self.fps = fps if fps and fps > 0 else 10.0
        self.sync_every_s = sync_every_s
        self.warn = warn
        self.writer = None
        self.size = None
        self.frames = 0             # every frame written, all segments
        self.segments = []          # type: List[Dict]
        self.synced = time.monotonic()
        self.problems = []          # type: List[str]

    @property
    def recording(self) -> Optional[str]:
        """The Matroska file being written now (None between segments)."""
        return self.segments[-1]["recording"] if self.writer is not None else None

    def _open(self, width: int, height: int) -> None:
        index = len(self.segments)
        recording = segment_path(self.path, index, RECORDING_EXT)
        if os.path.exists(recording):
            raise FileExistsError(errno.EEXIST, "an earlier recording is in the way", recording)
        from rescue_vslam.io.media import quiet_ffmpeg
        quiet_ffmpeg()
        writer = cv2.VideoWriter(recording, cv2.CAP_FFMPEG, cv2.VideoWriter_fourcc(*VIDEO_FOURCC),
                                 self.fps, (width, height))
        if not writer.isOpened():
            raise InputError("cannot write video %s" % recording)
        self.writer = writer
        self.size = (width, height)
        self.segments.append({"path": recording, "recording": recording,
                              "final": segment_path(self.path, index), "frames": 0,
                              "size": (width, height)})

    def write(self, image: np.ndarray) -> None:
        height, width = image.shape[:2]
        if self.writer is not None and (width, height) != self.size:
            self._finish_segment()
        if self.writer is None:
            self._open(width, height)
        self.writer.write(image)
        self.frames += 1
        self.segments[-1]["frames"] += 1
        if self.sync_every_s >= 0 and time.monotonic() - self.synced >= self.sync_every_s:
            _fsync(self.segments[-1]["recording"])
            self.synced = time.monotonic()

    def _finish_segment(self) -> None:
        segment = self.segments[-1]
        self.writer.release()
        self.writer = None
        _fsync(segment["recording"])
        problem = remux(segment["recording"], segment["final"])
        if problem is None:
            os.unlink(segment["recording"])
            _fsync(os.path.dirname(os.path.abspath(segment["final"])))
            segment["path"] = segment["final"]
        else:
            message = "%s kept as %s: %s" % (os.path.basename(segment["final"]),
                                             os.path.basename(segment["recording"]), problem)
            self.problems.append(message)
            if self.warn is not None:
                self.warn(message)

    def close(self) -> List[str]:
        """Finish the open segment; the files that hold the video now."""
        if self.writer is not None:
            self._finish_segment()
        return [segment["path"] for segment in self.segments]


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
