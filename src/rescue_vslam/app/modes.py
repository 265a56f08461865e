"""Image mode and video mode: loops around the pipeline that write docs/interfaces.md §4's
files."""

import os
import sys
from collections import Counter
from contextlib import ExitStack
from typing import Callable, Dict, List, Optional

import numpy as np

from rescue_vslam.params.loader import Config
from rescue_vslam.viz.overlays import draw_navigation_overlay, draw_sector_overlay, side_by_side
from rescue_vslam.io.media import VideoSource, read_image, read_mask
from rescue_vslam.io.outputs import (AnnotatedVideo, RecommendationCsv, as_output_dir,
                                     reference_folder, reference_indices, write_frame_artefacts,
                                     write_recommendations_csv, write_reference_frame)
from rescue_vslam.app import signals
from rescue_vslam.app.pipeline import Pipeline
from rescue_vslam.planning.plan import FramePlan
from rescue_vslam.planning.sectors import cell_label


def warn(message: str) -> None:
    print("warning: %s" % message, file=sys.stderr)


def sector_counts(plans: List[FramePlan], config: Config) -> Dict[str, int]:
    counts = Counter()
    for plan in plans:
        counts.update(person.sector for person in plan.persons)
    return {cell_label(r, c): counts.get(cell_label(r, c), 0)
            for r in range(config.grid_rows) for c in range(config.grid_cols)}


def sector_table(counts: Dict[str, float], config: Config, fmt: str = "%d") -> str:
    """The per-sector numbers laid out like the grid (A row on top)."""
    lines = []
    for r in range(config.grid_rows):
        cells = [cell_label(r, c) for c in range(config.grid_cols)]
        lines.append("  " + "  ".join("%s: %6s" % (name, fmt % counts[name]) for name in cells))
    return "\n".join(lines)


def describe_target(plan: FramePlan) -> str:
    target = plan.target
    if target is None:
        return "no person detected"
    det = target.detection
    length = target.path_length
    path = "unreachable" if length is None else "path %.2f cells" % length
    return ("target: sector %s, centroid (%.0f, %.0f), confidence %.2f, score %.3f, %s"
            % (target.sector, det.cx, det.cy, det.confidence, target.score, path))


def load_mask(mask_path: Optional[str], width: int, height: int, resize: bool) -> Optional[np.ndarray]:
    return None if mask_path is None else read_mask(mask_path, width, height, resize)


def run_image(image_path: str, out_dir, config: Config, mask_path: Optional[str] = None,
              resize_mask: bool = False, detector=None) -> FramePlan:
    """``out_dir``: a folder (what is there is replaced) or an OutputDir (the CLI's, checked)."""
    out = as_output_dir(out_dir)
    frame = read_image(image_path)
    height, width = frame.shape[:2]
    mask = load_mask(mask_path, width, height, resize_mask)
    pipeline = Pipeline(config, detector, mask)
    plan = pipeline.process(frame, with_cost_field=True)
    out_dir = out.begin()
    try:
        write_frame_artefacts(out_dir, frame, plan, config.grid_rows, config.grid_cols)
        write_recommendations_csv(os.path.join(out_dir, "recommendations.csv"), [(0, plan)])
    finally:
        out.end()
    print("%s: %d person(s), per sector:" % (image_path, len(plan.persons)))
    print(sector_table(sector_counts([plan], config), config))
    print(describe_target(plan))
    print("wrote %s" % out_dir)
    return plan


def annotate(frame: np.ndarray, plan: FramePlan, config: Config) -> np.ndarray:
    return side_by_side(draw_sector_overlay(frame, plan, config.grid_rows, config.grid_cols),
                        draw_navigation_overlay(frame, plan))


class AnnotationWriter:
    """Draws the overlays and encodes annotated.mp4 on a background thread, so the detector
    of the next frame runs while this one is drawn and encoded (OpenCV and numpy release the
    GIL). Frames keep their order; an error on the thread is raised on the next call."""

    def __init__(self, video: AnnotatedVideo, config: Config, depth: int = 4):
        import queue
        import threading
        self.video = video
        self.config = config
        self.queue = queue.Queue(maxsize=depth)
        self.error = None
        self.thread = threading.Thread(target=self._work, name="annotated-video", daemon=True)
        self.thread.start()

    def _work(self) -> None:
        while True:
            item = self.queue.get()
            if item is None:
                return
            if self.error is None:
                try:
                    self.video.write(annotate(item[0], item[1], self.config))
                except BaseException as exc:  # handed to the main thread
                    self.error = exc

    def _raise(self) -> None:
        if self.error is not None:
            raise self.error

    def write(self, frame: np.ndarray, plan: FramePlan) -> None:
        self._raise()
        self.queue.put((frame, plan))

    def close(self) -> None:
        """Finish every queued frame, then close the video (annotated.mp4 made from the
        crash-safe recording); once only."""
        if self.thread.is_alive():
            self.queue.put(None)
            self.thread.join()
        self.video.close()
        self._raise()


def _progress(total: int, disable: bool):
    from tqdm import tqdm
    return tqdm(total=total or None, unit="frame", desc="video", disable=disable,
                dynamic_ncols=True)


def regenerate_references(video_path: str, out_dir: str, wanted: List[int], done: List[int],
                          pipeline: Pipeline, config: Config) -> None:
    """After a truncated video: make the reference folders match the processed count."""
    import shutil
    for index in done:
        if index not in wanted:
            shutil.rmtree(reference_folder(out_dir, index), ignore_errors=True)
    missing = sorted(set(wanted) - set(done))
    if not missing:
        return
    for index, frame in enumerate(VideoSource(video_path, max_frames=missing[-1] + 1)):
        if index in missing:
            plan = pipeline.process(frame, with_cost_field=True)
            write_reference_frame(out_dir, index, frame, plan, config.grid_rows, config.grid_cols)


def run_video(video_path: str, out_dir, config: Config, mask_path: Optional[str] = None,
              resize_mask: bool = False, max_frames: Optional[int] = None, detector=None,
              progress: Optional[bool] = None,
              on_frame: Optional[Callable[[int, FramePlan], None]] = None) -> int:
    """Process a video; returns the number of frames processed. ``out_dir``: a folder (what
    is there is replaced) or an OutputDir (the CLI's, checked). A stop signal (see
    :mod:`rescue_vslam.app.signals`) ends the loop: the outputs then cover the frames done,
    with the reference frames reached and one of the last frame."""
    out = as_output_dir(out_dir)
    source = VideoSource(video_path, max_frames)
    mask = load_mask(mask_path, source.width, source.height, resize_mask)
    pipeline = Pipeline(config, detector, mask)
    expected = source.expected_count
    planned = set(reference_indices(expected))
    done_refs = []
    totals = Counter()
    targets = Counter()
    processed = 0
    last = None
    out_dir = out.begin()
    with ExitStack() as stack:
        stack.callback(out.end)
        csv_out = RecommendationCsv(os.path.join(out_dir, "recommendations.csv"))
        stack.callback(csv_out.close)
        annotated = AnnotatedVideo(os.path.join(out_dir, "annotated.mp4"), source.fps)
        video = AnnotationWriter(annotated, config)
        stack.callback(video.close)
        bar = _progress(expected, disable=not (sys.stderr.isatty() if progress is None
                                               else progress))
        stack.callback(bar.close)
        with signals.graceful():
            for index, frame in enumerate(source):
                if signals.requested():
                    break
                want_ref = index in planned
                plan = pipeline.process(frame, with_cost_field=want_ref)
                csv_out.write_frame(index, plan)
                video.write(frame, plan)
                if want_ref:
                    write_reference_frame(out_dir, index, frame, plan, config.grid_rows,
                                          config.grid_cols)
                    done_refs.append(index)
                totals.update(person.sector for person in plan.persons)
                if plan.target is not None:
                    targets[plan.target.sector] += 1
                processed = index + 1
                last = (index, frame)
                bar.update(1)
                if on_frame is not None:
                    on_frame(index, plan)
        bar.close()
        video.close()
        for problem in annotated.problems:
            warn(problem)
        if signals.requested():
            if last is not None and last[0] not in done_refs:
                plan = pipeline.process(last[1], with_cost_field=True)
                write_reference_frame(out_dir, last[0], last[1], plan, config.grid_rows,
                                      config.grid_cols)
        else:
            if expected and processed < expected:
                warn("%s ended after %d of %d frames (truncated?); outputs cover the %d frames "
                     "read" % (video_path, processed, expected, processed))
            wanted = reference_indices(processed)
            if sorted(done_refs) != wanted:
                regenerate_references(video_path, out_dir, wanted, done_refs, pipeline, config)
    print("%s: %d frame(s); mean persons per frame by sector:" % (video_path, processed))
    names = [cell_label(r, c) for r in range(config.grid_rows) for c in range(config.grid_cols)]
    print(sector_table({n: totals.get(n, 0) / max(processed, 1) for n in names}, config, "%.2f"))
    print("frames with the target in each sector:")
    print(sector_table({n: targets.get(n, 0) for n in names}, config))
    print("wrote %s" % out_dir)
    return processed
