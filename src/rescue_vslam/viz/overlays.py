"""Overlays drawn on the camera frame: the sector map and the navigation map."""

from functools import lru_cache
from typing import Optional, Sequence, Tuple

import cv2
import numpy as np

from rescue_vslam.planning.occupancy import cell_bounds
from rescue_vslam.planning.sectors import cell_label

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


def blend_layer(image: np.ndarray, layer: Tuple[np.ndarray, np.ndarray, np.ndarray]) -> np.ndarray:
    """``image`` with a sparse layer (flat pixel indices, their colours, their opacities)
    blended in place; touches only the layer's pixels, so it is cheap on a full frame."""
    index, colours, alpha = layer
    if index.size:
        flat = image.reshape(-1, 3)
        mixed = flat[index] * (1.0 - alpha) + colours * alpha
        flat[index] = mixed.astype(np.uint8)
    return image


def layer_from_canvas(canvas: np.ndarray, drawn: np.ndarray, alpha: np.ndarray):
    """A sparse layer from a drawn canvas: the pixels where ``drawn`` is set."""
    index = np.flatnonzero(drawn)
    return (index, canvas.reshape(-1, 3)[index].astype(np.float32),
            alpha.reshape(-1)[index, None].astype(np.float32))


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


@lru_cache(maxsize=16)
def sector_layer(height: int, width: int, rows: int, cols: int, alpha: float):
    """The sector grid lines and the corner labels, as one cached sparse layer."""
    thick, scale = _thickness(width), _text_scale(width)
    canvas = np.zeros((height, width, 3), np.uint8)
    opacity = np.zeros((height, width), np.float32)
    lines = _grid_lines((height, width), rows, cols, thick + 1)
    canvas[lines] = GRID_COLOUR
    opacity[lines] = alpha
    ys, xs = cell_bounds(height, rows), cell_bounds(width, cols)
    labels = np.zeros((height, width, 3), np.uint8)
    marked = np.zeros((height, width, 3), np.uint8)
    for r in range(rows):
        for c in range(cols):
            origin = (xs[c] + 4, ys[r] + 4)
            put_label(labels, cell_label(r, c), origin, GRID_COLOUR, scale * 1.2, max(1, thick),
                      background=(30, 30, 30))
            put_label(marked, cell_label(r, c), origin, (1, 1, 1), scale * 1.2, max(1, thick),
                      background=(1, 1, 1))
    in_label = marked[:, :, 0] > 0
    canvas[in_label] = labels[in_label]
    opacity[in_label] = min(1.0, alpha + 0.3)
    return layer_from_canvas(canvas, opacity > 0, opacity)


@lru_cache(maxsize=16)
def _navigation_layer(height: int, width: int, occupancy_bytes: bytes, rows: int, cols: int):
    occupancy = np.frombuffer(occupancy_bytes, np.uint8).reshape(rows, cols)
    ys, xs = cell_bounds(height, rows), cell_bounds(width, cols)
    canvas = np.zeros((height, width, 3), np.uint8)
    opacity = np.zeros((height, width), np.float32)
    for r, c in np.argwhere(occupancy != 0):
        canvas[ys[r]:ys[r + 1], xs[c]:xs[c + 1]] = OCCUPIED_COLOUR
        opacity[ys[r]:ys[r + 1], xs[c]:xs[c + 1]] = 0.6
    lines = _grid_lines((height, width), rows, cols, 1)
    canvas[lines] = GRID_COLOUR
    opacity[lines] = np.maximum(opacity[lines], 0.25)
    return layer_from_canvas(canvas, opacity > 0, opacity)


def navigation_layer(height: int, width: int, occupancy: np.ndarray):
    """The navigation grid and its occupied cells, as a sparse layer (cached per grid)."""
    occupancy = np.ascontiguousarray(occupancy != 0, dtype=np.uint8)
    return _navigation_layer(height, width, occupancy.tobytes(), *occupancy.shape)


def draw_detection(image: np.ndarray, det, text: str, colour: Colour, thickness: int,
                   scale: float) -> None:
    cv2.rectangle(image, (int(det.x1), int(det.y1)), (int(det.x2), int(det.y2)), colour, thickness)
    centre = (int(round(det.cx)), int(round(det.cy)))
    cv2.drawMarker(image, centre, colour, cv2.MARKER_CROSS, 6 * thickness + 6, thickness)
    cv2.circle(image, centre, 2 * thickness + 1, colour, -1)
    (_, h), base = cv2.getTextSize(text, FONT, scale, 1)
    put_label(image, text, (det.x1, det.y1 - h - base - 4), colour, scale)


def draw_sector_overlay(frame_bgr: np.ndarray, plan, grid_rows: int = 3, grid_cols: int = 3,
                        alpha: float = 0.45) -> np.ndarray:
    """The sector map of a FramePlan (see ``draw_sectors``), the recommended person (rank 1)
    in the target colour."""
    return draw_sectors(frame_bgr, [(p.detection, p.sector, p.rank == 1) for p in plan.persons],
                        grid_rows, grid_cols, alpha)


def draw_sectors(frame_bgr: np.ndarray, labelled: Sequence[Tuple[object, str, bool]],
                 grid_rows: int = 3, grid_cols: int = 3, alpha: float = 0.45) -> np.ndarray:
    """The frame with the sector grid (semi-transparent lines), a label in each sector's
    corner, and each person's box, centroid and sector label; ``labelled`` holds (detection,
    sector label, is the target) per person (the detector node has no plan, hence no
    target)."""
    height, width = frame_bgr.shape[:2]
    thick, scale = _thickness(width), _text_scale(width)
    out = blend_layer(frame_bgr.copy(), sector_layer(height, width, grid_rows, grid_cols, alpha))
    for det, sector, is_target in labelled:
        colour = TARGET_COLOUR if is_target else BOX_COLOUR
        text = "%s %.2f" % (sector, det.confidence)
        draw_detection(out, det, text, colour, thick, scale)
    put_label(out, "%d person(s)" % len(labelled), (4, height - 30), GRID_COLOUR, scale)
    return out


def cell_centre(row: int, col: int, ys: np.ndarray, xs: np.ndarray) -> Tuple[int, int]:
    """Pixel centre of navigation cell (row, col) given the cell edges."""
    return int((xs[col] + xs[col + 1] - 1) // 2), int((ys[row] + ys[row + 1] - 1) // 2)


def draw_navigation_overlay(frame_bgr: np.ndarray, plan) -> np.ndarray:
    """The frame with the navigation grid, occupied cells, every person (rank), START, the
    recommended GOAL and the A* path to it as a red polyline."""
    height, width = frame_bgr.shape[:2]
    rows, cols = plan.occupancy.shape
    thick, scale = _thickness(width), _text_scale(width)
    ys, xs = cell_bounds(height, rows), cell_bounds(width, cols)
    out = cv2.convertScaleAbs(frame_bgr, alpha=0.8)       # dimmed, so the overlay stands out
    blend_layer(out, navigation_layer(height, width, plan.occupancy))
    path = plan.target_path
    if path:
        points = np.array([cell_centre(r, c, ys, xs) for r, c in path], dtype=np.int32)
        cv2.polylines(out, [points.reshape(-1, 1, 2)], False, PATH_COLOUR, thick + 2, cv2.LINE_AA)
    for person in plan.persons:
        det, rank = person.detection, person.rank
        is_target = rank == 1
        colour = TARGET_COLOUR if is_target else BOX_COLOUR
        if is_target:
            r, c = person.cell
            cv2.rectangle(out, (int(xs[c]), int(ys[r])), (int(xs[c + 1]) - 1, int(ys[r + 1]) - 1),
                          TARGET_COLOUR, thick + 1)
        centre = (int(round(det.cx)), int(round(det.cy)))
        cv2.circle(out, centre, 4 * thick + 3, colour, -1)
        text = "#%d GOAL" % rank if is_target else "#%d" % rank
        if not person.reachable:
            text += " unreachable"
        put_label(out, text, (centre[0] + 6 * thick, centre[1] - 6 * thick), colour, scale)
    sx, sy = int(round(plan.start_px[0])), int(round(plan.start_px[1]))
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
