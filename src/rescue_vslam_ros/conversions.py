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


def recommendation_array_msg(header: Header, result) -> RecommendationArray:
    """RecommendationArray of a FrameResult: every person, rank 1 first."""
    out = RecommendationArray(header=header)
    for rank, index in enumerate(result.ranking, start=1):
        length = result.path_lengths[index]
        row, col = result.nav_cells[index]
        out.recommendations.append(Recommendation(
            detection_index=index, rank=rank, score=result.scores[index],
            reachable=length is not None, path_length=float("nan") if length is None else length,
            pixel_distance=result.pixel_distances[index], target_row=row, target_col=col,
            sector=result.sectors[index]))
    return out

