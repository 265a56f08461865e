"""People cut out of a static-camera video (the shared pedestrian video, vtest.avi) as RGBA
sprites: a median background over many frames, then per frame the colour difference with
shadows suppressed, morphology and connected components. A component whose size and shape
look like one upright person becomes a sprite (its pixels and a soft alpha). Components are
linked frame to frame into tracks, so a walker can be animated with its own gait.

Everything is deterministic for a given video file; the result is cached per process."""

import os
from typing import Dict, List, NamedTuple, Optional, Tuple

import cv2
import numpy as np

from rescue_vslam.paths import PACKAGE_ROOT

VIDEO_ENV = "RESCUE_VSLAM_VIDEO"


class Sprite(NamedTuple):
    """One person in one video frame: ``bgra`` cropped to the alpha's bounding box (uint8,
    alpha 0..255: 255 inside, a one-pixel soft edge), where they stood in the video."""
    bgra: np.ndarray
    frame: int
    box: Tuple[int, int, int, int]   # x, y, w, h in the video frame
    solidity: float                  # mask area / bounding-box area


class Track(NamedTuple):
    """The sprites of one person over consecutive video frames; ``direction`` is the sign of
    their horizontal motion in the video (+1 walking right, -1 left, 0 towards/away)."""
    sprites: List[Sprite]
    direction: int
    quality: float


def default_video() -> Optional[str]:
    """$RESCUE_VSLAM_VIDEO, else the copy ./rescue setup makes, else the shared data's."""
    for path in (os.environ.get(VIDEO_ENV, ""),
                 os.path.join(PACKAGE_ROOT, ".cache", "data", "vtest.avi"),
                 os.path.join(os.path.dirname(PACKAGE_ROOT), "shared", "data", "vtest.avi")):
        if path and os.path.isfile(path):
            return path
    return None


def _read_frames(path: str, indices) -> Dict[int, np.ndarray]:
    wanted = set(int(i) for i in indices)
    last = max(wanted) if wanted else -1
    cap = cv2.VideoCapture(path)
    out = {}
    i = 0
    try:
        while i <= last:
            if i in wanted:
                ok, frame = cap.read()
                if not ok:
                    break
                out[i] = frame
            elif not cap.grab():
                break
            i += 1
    finally:
        cap.release()
    return out


def frame_count(path: str) -> int:
    cap = cv2.VideoCapture(path)
    try:
        if not cap.isOpened():
            return 0
        n = int(cap.get(cv2.CAP_PROP_FRAME_COUNT))
    finally:
        cap.release()
    return n


def median_background(path: str, samples: int = 41) -> np.ndarray:
    """The per-pixel median of ``samples`` frames spread over the whole video."""
    n = frame_count(path)
    if n <= 0:
        raise ValueError("cannot read video: %s" % path)
    idx = np.unique(np.linspace(0, n - 1, min(samples, n)).round().astype(int))
    frames = _read_frames(path, idx)
    if not frames:
        raise ValueError("cannot read video: %s" % path)
    stack = np.stack([frames[i] for i in sorted(frames)])
    return np.median(stack, axis=0).astype(np.uint8)


def _gain(frame: np.ndarray, background: np.ndarray) -> float:
    """The global exposure change of ``frame`` against the background (a median ratio)."""
    f = float(np.median(frame[::8, ::8]))
    b = float(np.median(background[::8, ::8]))
    return b / max(1.0, f)


def _shadow_free(frame: np.ndarray, background: np.ndarray, gain: float,
                 threshold: float) -> np.ndarray:
    """The 0/255 mask of pixels that differ from the background and are not shadow (a shadow
    darkens every channel by a similar factor)."""
    f = frame.astype(np.float32) * gain + 1.0
    b = background.astype(np.float32) + 1.0
    diff = np.abs(f - b).max(axis=2)
    ratio = f / b
    rmax, rmin = ratio.max(axis=2), ratio.min(axis=2)
    shadow = (rmax < 0.95) & (rmin > 0.35) & (rmax - rmin < 0.12)
    return ((diff > threshold) & ~shadow).astype(np.uint8) * 255


def _clean(mask: np.ndarray) -> np.ndarray:
    mask = cv2.morphologyEx(mask, cv2.MORPH_OPEN, np.ones((2, 2), np.uint8))
    mask = cv2.morphologyEx(mask, cv2.MORPH_CLOSE,
                            cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (5, 7)))
    # fill holes: what the border can't reach from outside is inside
    h, w = mask.shape
    flood = np.pad(mask, 1)
    cv2.floodFill(flood, np.zeros((h + 4, w + 4), np.uint8), (0, 0), 255)
    return mask | cv2.bitwise_not(flood[1:-1, 1:-1])


def foreground_mask(frame: np.ndarray, background: np.ndarray, threshold: float = 32.0) -> np.ndarray:
    """A filled uint8 mask (0/255) of what differs from the background, shadows left out.
    Cheap first (a channel-max difference), exact only where something differs."""
    gain = _gain(frame, background)
    corrected = cv2.convertScaleAbs(frame, alpha=gain)
    d = cv2.absdiff(corrected, background)
    d = cv2.max(cv2.max(d[:, :, 0], d[:, :, 1]), d[:, :, 2])
    # where to look, found at half resolution
    small = cv2.resize(d, (d.shape[1] // 2, d.shape[0] // 2), interpolation=cv2.INTER_AREA)
    rough = cv2.dilate((small > threshold * 0.7).astype(np.uint8), np.ones((3, 3), np.uint8))
    out = np.zeros(d.shape, np.uint8)
    count, _, stats, _ = cv2.connectedComponentsWithStats(rough, connectivity=8)
    for lab in range(1, count):
        x, y, w, h, area = (int(v) * 2 for v in stats[lab])
        if h < 30 or area < 100:
            continue
        x, y = max(0, x - 2), max(0, y - 2)
        w, h = w + 4, h + 4
        sl = (slice(y, y + h), slice(x, x + w))
        out[sl] |= _clean(_shadow_free(frame[sl], background[sl], gain, threshold))
    return out


def _looks_like_one_person(w: int, h: int, area: int, x: int, y: int,
                           shape: Tuple[int, int]) -> bool:
    H, W = shape
    if h < 50 or h > 0.6 * H or w < 12:
        return False
    aspect = h / float(w)
    if aspect < 2.0 or aspect > 4.2:
        return False
    if area < 0.42 * w * h:
        return False
    return x > 2 and y > 2 and x + w < W - 2 and y + h < H - 2


def _cut(frame: np.ndarray, labels: np.ndarray, label: int, x: int, y: int, w: int,
         h: int) -> np.ndarray:
    m = (labels[y:y + h, x:x + w] == label).astype(np.uint8) * 255
    # smooth the outline (one-pixel spurs and notches), then a soft edge for the alpha
    m = cv2.morphologyEx(m, cv2.MORPH_OPEN, cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (3, 3)))
    alpha = cv2.GaussianBlur(m, (0, 0), 0.7)
    alpha[m == 0] = (alpha[m == 0] * 0.6).astype(np.uint8)
    bgra = np.dstack([frame[y:y + h, x:x + w], alpha])
    ys, xs = np.nonzero(alpha > 127)
    if len(ys) == 0:
        return bgra
    return np.ascontiguousarray(bgra[ys.min():ys.max() + 1, xs.min():xs.max() + 1])


def _iou(a: Tuple[int, int, int, int], b: Tuple[int, int, int, int]) -> float:
    ax, ay, aw, ah = a
    bx, by, bw, bh = b
    iw = min(ax + aw, bx + bw) - max(ax, bx)
    ih = min(ay + ah, by + bh) - max(ay, by)
    if iw <= 0 or ih <= 0:
        return 0.0
    inter = iw * ih
    return inter / float(aw * ah + bw * bh - inter)


def extract_tracks(path: str, first: int = 0, last: Optional[int] = None, step: int = 2,
                   min_length: int = 8) -> List[Track]:
    """Tracks of single people in frames ``first`` .. ``last`` (every ``step``-th)."""
    background = median_background(path)
    n = frame_count(path)
    last = n - 1 if last is None else min(last, n - 1)
    cap = cv2.VideoCapture(path)
    tracks = []          # finished: lists of (Sprite)
    active = []          # [sprites list, last box, missed]
    i = 0
    try:
        while i <= last:
            if i < first or (i - first) % step:
                if not cap.grab():
                    break
                i += 1
                continue
            ok, frame = cap.read()
            if not ok:
                break
            mask = foreground_mask(frame, background)
            count, labels, stats, _ = cv2.connectedComponentsWithStats(mask, connectivity=8)
            found = []
            for lab in range(1, count):
                x, y, w, h, area = (int(v) for v in stats[lab])
                if _looks_like_one_person(w, h, area, x, y, mask.shape):
                    found.append((lab, (x, y, w, h), area / float(w * h)))
            used = set()
            still = []
            for trk in active:
                best, best_iou = None, 0.3
                for j, (lab, box, sol) in enumerate(found):
                    if j in used:
                        continue
                    ratio = box[3] / float(trk[1][3])
                    o = _iou(trk[1], box)
                    if o > best_iou and 0.85 < ratio < 1.18:
                        best, best_iou = j, o
                if best is None:
                    if len(trk[0]) >= min_length:
                        tracks.append(trk[0])
                    continue
                used.add(best)
                lab, box, sol = found[best]
                trk[0].append(Sprite(_cut(frame, labels, lab, *box), i, box, sol))
                trk[1] = box
                still.append(trk)
            for j, (lab, box, sol) in enumerate(found):
                if j not in used:
                    still.append([[Sprite(_cut(frame, labels, lab, *box), i, box, sol)], box, 0])
            active = still
            i += 1
    finally:
        cap.release()
    tracks.extend(t[0] for t in active if len(t[0]) >= min_length)
    out = []
    for sprites in tracks:
        xs = [s.box[0] + s.box[2] / 2.0 for s in sprites]
        dx = (xs[-1] - xs[0]) / max(1, len(xs) - 1)
        direction = 0 if abs(dx) < 0.4 else (1 if dx > 0 else -1)
        heights = np.array([s.box[3] for s in sprites], float)
        sol = float(np.mean([s.solidity for s in sprites]))
        steadiness = 1.0 - min(1.0, float(np.std(heights) / np.mean(heights)) * 5.0)
        quality = float(np.median(heights)) * sol * max(0.1, steadiness)
        out.append(Track(sprites, direction, quality))
    out.sort(key=lambda t: (-t.quality, t.sprites[0].frame, t.sprites[0].box))
    return out


_CACHE = {}  # type: Dict[Tuple[str, float, int], List[Track]]


def load_tracks(path: str) -> List[Track]:
    """``extract_tracks`` of the whole video, cached per process (keyed by the file's path,
    size and modification time)."""
    st = os.stat(path)
    key = (os.path.realpath(path), st.st_mtime, st.st_size)
    if key not in _CACHE:
        _CACHE.clear()
        _CACHE[key] = extract_tracks(path)
    return _CACHE[key]
