"""Library results <-> rescue_vslam messages: detections and recommendations."""

from typing import List, Sequence

from std_msgs.msg import Header

from rescue_vslam.detection.detector import Detection as LibDetection
from rescue_vslam.msg import Detection, DetectionArray, Recommendation, RecommendationArray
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


def recommendation_array_msg(header: Header, plan) -> RecommendationArray:
    """RecommendationArray of a FramePlan: every person, rank 1 first."""
    out = RecommendationArray(header=header)
    for person in plan.ranked:
        length = person.path_length
        row, col = person.cell
        out.recommendations.append(Recommendation(
            detection_index=person.index, rank=person.rank, score=person.score,
            reachable=person.reachable, path_length=float("nan") if length is None else length,
            pixel_distance=person.pixel_distance, target_row=row, target_col=col,
            sector=person.sector))
    return out

