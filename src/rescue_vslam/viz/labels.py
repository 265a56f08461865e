"""Where labels go in a top view: beside their markers, clear of the other markers and of
the labels already placed. Used by mission_map.png (pixels) and the survivors' rviz markers
(metres)."""

from typing import List, Sequence, Tuple


def box_overlap(a, b) -> float:
    """The area two boxes (x0, y0, x1, y1) share."""
    w = min(a[2], b[2]) - max(a[0], b[0])
    h = min(a[3], b[3]) - max(a[1], b[1])
    return w * h if w > 0 and h > 0 else 0.0


def label_offsets(centres: Sequence[Tuple[float, float]], widths: Sequence[float],
                  text_h: float, radius: float, gap: float) -> List[Tuple[float, float]]:
    """Where each label's centre goes relative to its cylinder, in a top view's 2-D
    coordinates (x: along the text, y: across it), greedily in order: candidate spots on
    rings around the cylinder (``gap`` away on the +y side first), each scored by the area
    its box covers of the other cylinders (``radius``) and of the labels already placed;
    the first spot covering nothing wins, else the one covering least."""
    discs = [(cx - radius, cy - radius, cx + radius, cy + radius) for cx, cy in centres]
    placed = []      # type: List[Tuple[float, float, float, float]]
    out = []
    for k, ((cx, cy), w) in enumerate(zip(centres, widths)):
        best = None
        for ring in (1.0, 2.0, 3.0):
            for ux, uy in ((0, 1), (1, 1), (-1, 1), (1, 0), (-1, 0), (0, -1), (1, -1), (-1, -1)):
                dx = ux * (ring * gap + 0.5 * w) if ux else 0.0
                dy = uy * (ring * gap + 0.5 * text_h) if uy else 0.0
                box = (cx + dx - 0.5 * w, cy + dy - 0.5 * text_h,
                       cx + dx + 0.5 * w, cy + dy + 0.5 * text_h)
                cost = sum(box_overlap(box, d) for i, d in enumerate(discs) if i != k) + \
                    sum(box_overlap(box, b) for b in placed)
                if best is None or cost < best[0] - 1e-12:
                    best = (cost, (dx, dy), box)
                if cost == 0.0:
                    break
            if best[0] == 0.0:
                break
        placed.append(best[2])
        out.append(best[1])
    return out
