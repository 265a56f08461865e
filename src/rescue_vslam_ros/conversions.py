"""Library results <-> rescue_vslam messages: detections, recommendations, and back from the
planner's messages to the library's per-frame plan (what the recorder writes)."""

import math
from typing import List, Optional, Sequence

import numpy as np
from std_msgs.msg import Header

from rescue_vslam.detection.detector import Detection as LibDetection
from rescue_vslam.msg import Detection, DetectionArray, Recommendation, RecommendationArray
from rescue_vslam.planning.astar import path_cost
from rescue_vslam.planning.plan import FramePlan, PersonPlan, start_pixel
from rescue_vslam.planning.sectors import grid_cell, sector_label


def detection_array_msg(header: Header, width: int, height: int,
                        detections: Sequence[LibDetection], config) -> DetectionArray:
    """DetectionArray (header = the image's) with each detection's sector and navigation cell."""
    out = DetectionArray(header=header, image_width=width, image_height=height)
    for det in detections:
        row, col = grid_cell(det.cx, det.cy, width, height, config.nav_rows, config.nav_cols)
        out.detections.append(Detection(
            label=det.label, class_id=det.class_id, confidence=det.confidence,
            x1=det.x1, y1=det.y1, x2=det.x2, y2=det.y2, cx=det.cx, cy=det.cy,
            sector=sector_label(det.cx, det.cy, width, height, config.grid_rows, config.grid_cols),
            nav_row=row, nav_col=col))
    return out


def library_detections(msg: DetectionArray) -> List[LibDetection]:
    return [LibDetection(d.class_id, d.label, d.confidence, d.x1, d.y1, d.x2, d.y2, d.cx, d.cy)
            for d in msg.detections]


def recommendation_array_msg(header: Header, plan: FramePlan) -> RecommendationArray:
    """RecommendationArray of a FramePlan: every person, rank 1 first, with its A* path."""
    out = RecommendationArray(header=header)
    for person in plan.ranked:
        length = person.path_length
        row, col = person.cell
        path = person.path or []
        out.recommendations.append(Recommendation(
            detection_index=person.index, rank=person.rank, score=person.score,
            reachable=person.reachable, path_length=float("nan") if length is None else length,
            pixel_distance=person.pixel_distance, target_row=row, target_col=col,
            sector=person.sector, path_rows=[int(r) for r, _ in path],
            path_cols=[int(c) for _, c in path]))
    return out


def occupancy_array(grid) -> np.ndarray:
    """A nav_msgs/OccupancyGrid as the library's occupancy (uint8 rows x cols, 1 where the
    cell is not free: occupied, or unknown (-1))."""
    data = np.asarray(grid.data, dtype=np.int16)
    if data.size != grid.info.width * grid.info.height:
        raise ValueError("occupancy grid holds %d cells, not %dx%d"
                         % (data.size, grid.info.width, grid.info.height))
    return (data.reshape(grid.info.height, grid.info.width) != 0).astype(np.uint8)


def frame_plan(detections: DetectionArray, recommendations: RecommendationArray, occupancy,
               start_px: Optional[Sequence[float]] = None) -> FramePlan:
    """The planner's answer as the library's FramePlan, without planning again: the persons of
    ``detections`` with the rank, score, pixel distance, target cell, sector and A* path of
    their recommendation; the path cost is that of the path cells (as ``plan_frame`` computes
    it). ``occupancy`` is the planner's grid (an OccupancyGrid or an array); ``start_px`` the
    start pixel of the planner's configuration (None: bottom centre). Raises ValueError when
    the messages do not describe one frame's plan (every detection ranked exactly once, path
    cells in pairs, a path for each reachable person)."""
    occ = occupancy if isinstance(occupancy, np.ndarray) else occupancy_array(occupancy)
    width, height = int(detections.image_width), int(detections.image_height)
    dets = library_detections(detections)
    recs = {}
    for rec in recommendations.recommendations:
        index = int(rec.detection_index)
        if index >= len(dets) or index in recs:
            raise ValueError("recommendation for detection %d: %s" % (
                index, "ranked twice" if index in recs else
                "only %d detection(s)" % len(dets)))
        recs[index] = rec
    if len(recs) != len(dets):
        missing = sorted(set(range(len(dets))) - set(recs))
        raise ValueError("detection(s) %s have no recommendation" % missing)
    persons = []
    for index, det in enumerate(dets):
        rec = recs[index]
        if len(rec.path_rows) != len(rec.path_cols):
            raise ValueError("recommendation for detection %d: %d path rows but %d path columns"
                             % (index, len(rec.path_rows), len(rec.path_cols)))
        path = [(int(r), int(c)) for r, c in zip(rec.path_rows, rec.path_cols)] or None
        if rec.reachable and path is None:
            raise ValueError("recommendation for detection %d: reachable but no path cells"
                             % index)
        if not rec.reachable:
            path = None
        persons.append(PersonPlan(
            index, det, rec.sector, (int(rec.target_row), int(rec.target_col)), path,
            None if path is None else path_cost(path), float(rec.pixel_distance),
            float(rec.score), int(rec.rank)))
    start = start_pixel(width, height, start_px)
    rows, cols = occ.shape
    return FramePlan(width, height, tuple(persons), occ, start,
                     grid_cell(start[0], start[1], width, height, rows, cols))


# vision_msgs (rescue_vslam_ros.vision) ---------------------------------------------------

def vision_array_msg(msg: DetectionArray, vision_msgs):
    """vision_msgs/Detection2DArray of a DetectionArray (``vision_msgs``: the module
    ``vision_msgs.msg``): header = the image's (the array's and each detection's), one
    hypothesis per detection (id = COCO class id, score = confidence), the box as centre
    (theta 0) and size in pixels; no source image."""
    out = vision_msgs.Detection2DArray(header=msg.header)
    for det in msg.detections:
        one = vision_msgs.Detection2D(header=msg.header)
        one.results.append(vision_msgs.ObjectHypothesisWithPose(
            id=int(det.class_id), score=float(det.confidence)))
        one.bbox.center.x = (det.x1 + det.x2) / 2.0
        one.bbox.center.y = (det.y1 + det.y2) / 2.0
        one.bbox.size_x = float(det.x2 - det.x1)
        one.bbox.size_y = float(det.y2 - det.y1)
        out.detections.append(one)
    return out


def vision_image_size(msg) -> Optional[tuple]:
    """(width, height) of a Detection2DArray's source image, when one of its detections
    carries it (most detectors leave source_img empty: then None)."""
    for det in msg.detections:
        img = det.source_img
        if img.width > 0 and img.height > 0:
            return int(img.width), int(img.height)
    return None


def detections_from_vision(msg, width: int, height: int, config) -> DetectionArray:
    """A vision_msgs/Detection2DArray (any detector's) as our DetectionArray for frames of
    width x height: each detection as its best hypothesis among ``config.classes``, kept when
    that scores ``config.min_conf`` or more; box = the axis-aligned box around the (possibly
    rotated) bbox; sector and navigation cell computed here (DESIGN §2); in descending
    confidence, as the detector gives them; header = the message's."""
    from rescue_vslam.detection.detector import make_detection
    from rescue_vslam_ros.vision import box_corners, hypothesis_id_score
    wanted = set(int(c) for c in config.classes)
    kept = []
    for det in msg.detections:
        best = None
        for hyp in det.results:
            cls, score = hypothesis_id_score(hyp)
            if cls in wanted and (best is None or score > best[1]):
                best = (cls, score)
        if best is None or not best[1] >= config.min_conf:
            continue
        box = det.bbox
        x1, y1, x2, y2 = box_corners(box.center.x, box.center.y, box.size_x, box.size_y,
                                     box.center.theta)
        if not all(math.isfinite(v) for v in (x1, y1, x2, y2)):
            continue
        kept.append(make_detection(best[0], COCO_NAMES.get(best[0], str(best[0])), best[1],
                                   x1, y1, x2, y2))
    kept.sort(key=lambda d: -d.confidence)
    return detection_array_msg(msg.header, width, height, kept, config)


# the label of a class id that comes without a name (vision_msgs carries ids only)
COCO_NAMES = {0: "person"}
