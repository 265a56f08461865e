"""Overlays drawn on the camera frame: the sector map and the navigation map."""

from typing import Optional, Sequence, Tuple

import cv2
import numpy as np

from .occupancy import cell_bounds
from .sectors import cell_label

Colour = Tuple[int, int, int]
GRID_COLOUR = (255, 255, 255)
BOX_COLOUR = (60, 220, 60)
TARGET_COLOUR = (0, 160, 255)
PATH_COLOUR = (0, 0, 255)
START_COLOUR = (255, 160, 0)
OCCUPIED_COLOUR = (40, 40, 160)
FONT = cv2.FONT_HERSHEY_SIMPLEX


def _text_scale(width: int) -> float:
    return max(0.4, min(1.2, width / 1400.0))


def _thickness(width: int) -> int:
    return max(1, int(round(width / 640.0)))


def blend(base: np.ndarray, layer: np.ndarray, mask: np.ndarray, alpha: float) -> np.ndarray:
    """``base`` with ``layer`` laid over it at opacity ``alpha`` where ``mask`` is set."""
    out = base.copy()
    mixed = cv2.addWeighted(base, 1.0 - alpha, layer, alpha, 0.0)
    out[mask] = mixed[mask]
    return out


def put_label(image: np.ndarray, text: str, origin: Tuple[int, int], colour: Colour,
              scale: float, thickness: int = 1, background: Optional[Colour] = (0, 0, 0)) -> None:
    """Text with its top-left corner at ``origin`` on a filled background box."""
    (w, h), base = cv2.getTextSize(text, FONT, scale, thickness)
    x, y = int(origin[0]), int(origin[1])
    x = min(max(x, 0), max(image.shape[1] - w - 2, 0))
    y = min(max(y, 0), max(image.shape[0] - h - base - 2, 0))
    if background is not None:
        cv2.rectangle(image, (x, y), (x + w + 4, y + h + base + 4), background, -1)
    cv2.putText(image, text, (x + 2, y + h + 2), FONT, scale, colour, thickness, cv2.LINE_AA)


def _grid_lines(shape: Tuple[int, int], rows: int, cols: int, thickness: int) -> np.ndarray:
    height, width = shape
    lines = np.zeros((height, width), dtype=np.uint8)
    for y in cell_bounds(height, rows)[1:-1]:
        cv2.line(lines, (0, int(y)), (width - 1, int(y)), 255, thickness)
    for x in cell_bounds(width, cols)[1:-1]:
        cv2.line(lines, (int(x), 0), (int(x), height - 1), 255, thickness)
    return lines > 0


def draw_detection(image: np.ndarray, det, text: str, colour: Colour, thickness: int,
                   scale: float) -> None:
    cv2.rectangle(image, (int(det.x1), int(det.y1)), (int(det.x2), int(det.y2)), colour, thickness)
    centre = (int(round(det.cx)), int(round(det.cy)))
    cv2.drawMarker(image, centre, colour, cv2.MARKER_CROSS, 6 * thickness + 6, thickness)
    cv2.circle(image, centre, 2 * thickness + 1, colour, -1)
    (_, h), base = cv2.getTextSize(text, FONT, scale, 1)
    put_label(image, text, (det.x1, det.y1 - h - base - 4), colour, scale)


def draw_sector_overlay(frame_bgr: np.ndarray, result, grid_rows: int = 3, grid_cols: int = 3,
                        alpha: float = 0.45) -> np.ndarray:
    """The frame with the sector grid (semi-transparent lines), a label in each sector's
    corner, and each detection's box, centroid and sector label."""
    height, width = frame_bgr.shape[:2]
    thick, scale = _thickness(width), _text_scale(width)
    lines = _grid_lines((height, width), grid_rows, grid_cols, thick + 1)
    out = blend(frame_bgr, np.full_like(frame_bgr, 255), lines, alpha)
    ys, xs = cell_bounds(height, grid_rows), cell_bounds(width, grid_cols)
    labels = out.copy()
    for r in range(grid_rows):
        for c in range(grid_cols):
            put_label(labels, cell_label(r, c), (xs[c] + 4, ys[r] + 4), GRID_COLOUR, scale * 1.2,
                      max(1, thick), background=(30, 30, 30))
    out = cv2.addWeighted(out, 1.0 - alpha, labels, alpha, 0.0)
    for index, det in enumerate(result.detections):
        colour = TARGET_COLOUR if index == result.target else BOX_COLOUR
        text = "%s %.2f" % (result.sectors[index], det.confidence)
        draw_detection(out, det, text, colour, thick, scale)
    put_label(out, "%d person(s)" % len(result.detections), (4, height - 30), GRID_COLOUR, scale)
    return out


def cell_centre(row: int, col: int, ys: np.ndarray, xs: np.ndarray) -> Tuple[int, int]:
    """Pixel centre of navigation cell (row, col) given the cell edges."""
    return int((xs[col] + xs[col + 1] - 1) // 2), int((ys[row] + ys[row + 1] - 1) // 2)


def draw_navigation_overlay(frame_bgr: np.ndarray, result, alpha: float = 0.5) -> np.ndarray:
    """The frame with the navigation grid, occupied cells, every person (rank), START, the
    recommended GOAL and the A* path to it as a red polyline."""
    height, width = frame_bgr.shape[:2]
    rows, cols = result.occupancy.shape
    thick, scale = _thickness(width), _text_scale(width)
    ys, xs = cell_bounds(height, rows), cell_bounds(width, cols)
    out = (frame_bgr * 0.8).astype(np.uint8)
    occupied = np.zeros((height, width), dtype=bool)
    for r, c in np.argwhere(result.occupancy != 0):
        occupied[ys[r]:ys[r + 1], xs[c]:xs[c + 1]] = True
    out = blend(out, np.full_like(out, OCCUPIED_COLOUR), occupied, 0.6)
    out = blend(out, np.full_like(out, 255), _grid_lines((height, width), rows, cols, 1), 0.25)
    path = result.target_path
    if path:
        points = np.array([cell_centre(r, c, ys, xs) for r, c in path], dtype=np.int32)
        cv2.polylines(out, [points.reshape(-1, 1, 2)], False, PATH_COLOUR, thick + 2, cv2.LINE_AA)
    for index, det in enumerate(result.detections):
        rank = result.rank_of(index)
        is_target = index == result.target
        colour = TARGET_COLOUR if is_target else BOX_COLOUR
        if is_target:
            r, c = result.nav_cells[index]
            cv2.rectangle(out, (int(xs[c]), int(ys[r])), (int(xs[c + 1]) - 1, int(ys[r + 1]) - 1),
                          TARGET_COLOUR, thick + 1)
        centre = (int(round(det.cx)), int(round(det.cy)))
        cv2.circle(out, centre, 4 * thick + 3, colour, -1)
        text = "#%d GOAL" % rank if is_target else "#%d" % rank
        if result.paths[index] is None:
            text += " unreachable"
        put_label(out, text, (centre[0] + 6 * thick, centre[1] - 6 * thick), colour, scale)
    sx, sy = int(round(result.start_px[0])), int(round(result.start_px[1]))
    cv2.circle(out, (sx, sy), 6 * thick + 3, START_COLOUR, -1)
    (tw, th), _ = cv2.getTextSize("START", FONT, scale, 1)
    put_label(out, "START", (sx - tw // 2, sy - th - 12 * thick), START_COLOUR, scale)
    return out


def side_by_side(left: np.ndarray, right: np.ndarray) -> np.ndarray:
    """Two images of one frame next to each other (the right one resized to the left's height)."""
    if right.shape[0] != left.shape[0]:
        scale = left.shape[0] / float(right.shape[0])
        right = cv2.resize(right, (int(round(right.shape[1] * scale)), left.shape[0]))
    return np.hstack([left, right])
