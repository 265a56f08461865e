"""Procedural textures for the rooms: painted, brick, panelled and tiled walls with posters,
notice boards, doors, radiators, shelves and windows on them (different on every wall, so
ORB finds corners and no two places look alike); tiled, wooden, carpet and concrete floors
per room; a ceiling of tiles with lamp panels. Light from the ceiling lamps of each room is
baked into every texture (brighter under a lamp, darker in the corners, a tint per room).

All are BGR uint8; a wall texture's row 0 is at the ceiling, its last row at the floor."""

import math
from typing import Dict, Tuple

import cv2
import numpy as np

WALL_PAINTS = [  # BGR
    (208, 214, 220), (165, 196, 218), (214, 196, 166), (170, 205, 178), (176, 178, 182),
    (150, 212, 228), (150, 168, 214), (196, 184, 200), (120, 170, 200), (200, 210, 190),
    (140, 150, 160), (188, 200, 140),
]
TINTS = [(1.0, 1.0, 1.0), (0.9, 0.98, 1.08), (1.07, 1.0, 0.93), (0.95, 1.0, 1.03),
         (1.0, 1.02, 0.97)]


def noise(h: int, w: int, rng: np.random.Generator, scales=((3, 0.4), (12, 0.6), (48, 1.0))) -> np.ndarray:
    """Multi-scale value noise, float32, roughly zero mean and unit range."""
    out = np.zeros((h, w), np.float32)
    for s, a in scales:
        g = rng.random((max(2, h // s + 2), max(2, w // s + 2))).astype(np.float32) - 0.5
        out += a * cv2.resize(g, (w + 2 * s, h + 2 * s), interpolation=cv2.INTER_CUBIC)[s:s + h, s:s + w]
    total = sum(a for _, a in scales)
    return out / total


def specks(h: int, w: int, rng: np.random.Generator, density: float, amplitude: float) -> np.ndarray:
    """Sparse small light and dark blobs (a few texels across), float32 around 0."""
    impulses = (rng.random((h, w)) < density).astype(np.float32)
    impulses *= rng.choice(np.array([-1.0, 1.0], np.float32), size=(h, w))
    blobs = cv2.GaussianBlur(impulses, (0, 0), 1.0)
    return np.clip(blobs * (amplitude / 0.155), -0.5, 0.5)   # a lone blob's peak -> amplitude


def _shade(colour, k: float) -> Tuple[int, int, int]:
    return tuple(int(np.clip(c * k, 0, 255)) for c in colour)


def _random_colour(rng: np.random.Generator, lo: int = 20, hi: int = 235) -> Tuple[int, int, int]:
    return tuple(int(v) for v in rng.integers(lo, hi, 3))


def _art(w: int, h: int, rng: np.random.Generator) -> np.ndarray:
    """A poster or a painting: blobs, stripes, a gradient or a grid of shapes."""
    img = np.empty((h, w, 3), np.uint8)
    img[:] = _random_colour(rng, 40, 240)
    kind = int(rng.integers(0, 4))
    if kind == 0:
        for _ in range(int(rng.integers(4, 12))):
            c = (int(rng.integers(0, w)), int(rng.integers(0, h)))
            r = int(rng.integers(max(2, min(w, h) // 12), max(3, min(w, h) // 3)))
            cv2.circle(img, c, r, _random_colour(rng), -1, cv2.LINE_AA)
    elif kind == 1:
        k = int(rng.integers(3, 9))
        vertical = rng.random() < 0.5
        for i in range(k):
            a, b = i * (w if vertical else h) // k, (i + 1) * (w if vertical else h) // k
            col = _random_colour(rng)
            if vertical:
                img[:, a:b] = col
            else:
                img[a:b, :] = col
    elif kind == 2:
        y = np.linspace(0, 1, h, dtype=np.float32)[:, None, None]
        c0 = np.array(_random_colour(rng), np.float32)
        c1 = np.array(_random_colour(rng), np.float32)
        img[:] = np.clip(c0 * (1 - y) + c1 * y, 0, 255).astype(np.uint8)
        for _ in range(int(rng.integers(2, 6))):
            p = [(int(rng.integers(0, w)), int(rng.integers(0, h))) for _ in range(3)]
            cv2.fillPoly(img, [np.array(p, np.int32)], _random_colour(rng), cv2.LINE_AA)
    else:
        n = int(rng.integers(2, 5))
        for i in range(n):
            for j in range(n):
                x0, y0 = i * w // n, j * h // n
                x1, y1 = (i + 1) * w // n - 2, (j + 1) * h // n - 2
                cv2.rectangle(img, (x0 + 2, y0 + 2), (x1, y1), _random_colour(rng), -1)
    # some text-like lines (title, caption)
    for _ in range(int(rng.integers(0, 3))):
        y = int(rng.integers(h // 10, h - h // 10 + 1))
        x = int(rng.integers(0, max(1, w // 3)))
        length = int(rng.integers(w // 4, max(w // 4 + 1, w - x)))
        cv2.line(img, (x, y), (min(w - 1, x + length), y), _random_colour(rng, 0, 80),
                 max(1, h // 40))
    return img


def _framed(tex: np.ndarray, x: int, y: int, art: np.ndarray, border: int,
            colour) -> None:
    h, w = art.shape[:2]
    H, W = tex.shape[:2]
    x0, y0 = max(0, x - border), max(0, y - border)
    x1, y1 = min(W, x + w + border), min(H, y + h + border)
    tex[y0:y1, x0:x1] = colour
    xa, ya = max(0, x), max(0, y)
    xb, yb = min(W, x + w), min(H, y + h)
    if xb > xa and yb > ya:
        tex[ya:yb, xa:xb] = art[ya - y:yb - y, xa - x:xb - x]


def _item(tex: np.ndarray, x0: int, x1: int, ppm: float, rng: np.random.Generator,
          paint) -> None:
    """One thing on the wall between texture columns x0 and x1."""
    H, W = tex.shape[:2]
    height = H / ppm

    def row(h_above_floor: float) -> int:
        return int(round((height - h_above_floor) * ppm))

    w = x1 - x0
    kind = rng.choice(["poster", "poster", "board", "door", "radiator", "shelf", "window",
                       "sign", "cabinet"])
    if kind == "poster":
        ph = int(rng.uniform(0.35, 0.9) * ppm)
        top = row(rng.uniform(1.25, 1.95))
        art = _art(w, ph, rng)
        _framed(tex, x0, top, art, int(rng.integers(2, 6)), _random_colour(rng, 10, 120))
    elif kind == "board":
        bh = int(rng.uniform(0.6, 1.0) * ppm)
        top = row(rng.uniform(1.6, 1.95))
        board = np.empty((bh, w, 3), np.uint8)
        board[:] = (70, 120, 170)
        grain = (18 * noise(bh, w, rng, ((2, 1.0), (5, 0.6)))).astype(np.int16)
        board = np.clip(board.astype(np.int16) + grain[..., None], 0, 255).astype(np.uint8)
        for _ in range(int(w * bh / (ppm * ppm) * 14) + 2):
            pw, pp = int(rng.uniform(0.08, 0.25) * ppm), int(rng.uniform(0.1, 0.3) * ppm)
            px, py = int(rng.integers(0, max(1, w - pw))), int(rng.integers(0, max(1, bh - pp)))
            col = (int(rng.integers(200, 250)),) * 3 if rng.random() < 0.6 else _random_colour(rng, 120, 250)
            cv2.rectangle(board, (px, py), (px + pw, py + pp), col, -1)
            for k in range(int(rng.integers(0, 5))):
                yy = py + 4 + k * 5
                if yy < py + pp - 2:
                    cv2.line(board, (px + 3, yy), (px + pw - 3, yy), (60, 60, 60), 1)
            cv2.circle(board, (px + pw // 2, py + 3), 2, _random_colour(rng), -1)
        _framed(tex, x0, top, board, 4, (40, 60, 90))
    elif kind == "door":
        dw = min(w, int(0.9 * ppm))
        top = row(2.05)
        wood = np.array(_random_colour(rng, 40, 200), np.float32)
        door = np.empty((H - top, dw, 3), np.float32)
        door[:] = wood
        door *= (1 + 0.12 * noise(H - top, dw, rng, ((1, 0.3), (4, 1.0))))[..., None]
        door = np.clip(door, 0, 255).astype(np.uint8)
        for (a, b) in ((0.08, 0.45), (0.55, 0.92)):
            cv2.rectangle(door, (int(0.15 * dw), int(a * door.shape[0])),
                          (int(0.85 * dw), int(b * door.shape[0])), _shade(wood, 0.7), 2)
        hy = door.shape[0] - int(1.0 * ppm)
        cv2.rectangle(door, (int(0.78 * dw), hy - 3), (int(0.92 * dw), hy + 3), (40, 40, 40), -1)
        _framed(tex, x0 + (w - dw) // 2, top, door, 6, _shade(paint, 0.75))
    elif kind == "radiator":
        rw = min(w, int(rng.uniform(0.8, 1.4) * ppm))
        top, bottom = row(0.75), row(0.15)
        rad = np.empty((bottom - top, rw, 3), np.uint8)
        rad[:] = (235, 238, 240)
        for xx in range(0, rw, 6):
            cv2.line(rad, (xx, 0), (xx, rad.shape[0] - 1), (150, 155, 160), 2)
        _framed(tex, x0 + (w - rw) // 2, top, rad, 2, (170, 175, 180))
    elif kind == "shelf":
        sw = min(w, int(rng.uniform(0.8, 1.6) * ppm))
        top, bottom = row(rng.uniform(1.6, 2.1)), row(0.0)
        sh = bottom - top
        shelf = np.empty((sh, sw, 3), np.uint8)
        shelf[:] = (40, 60, 90)
        levels = int(rng.integers(3, 6))
        for k in range(levels):
            y0, y1 = k * sh // levels + 4, (k + 1) * sh // levels - 2
            xx = 4
            while xx < sw - 6:
                bw = int(rng.integers(4, 14))
                bh = int((y1 - y0) * rng.uniform(0.55, 0.95))
                cv2.rectangle(shelf, (xx, y1 - bh), (min(sw - 5, xx + bw), y1), _random_colour(rng), -1)
                xx += bw + int(rng.integers(0, 3))
            cv2.rectangle(shelf, (0, y1), (sw - 1, y1 + 3), (30, 45, 70), -1)
        _framed(tex, x0 + (w - sw) // 2, top, shelf, 3, (25, 35, 55))
    elif kind == "window":
        ww = min(w, int(rng.uniform(0.8, 1.5) * ppm))
        top, bottom = row(2.1), row(0.95)
        wh = bottom - top
        y = np.linspace(0, 1, wh, dtype=np.float32)[:, None, None]
        sky = np.array([245, 215, 170], np.float32) * (1 - y) + np.array([235, 230, 220], np.float32) * y
        win = np.repeat(sky, ww, axis=1).astype(np.uint8)
        for _ in range(int(rng.integers(2, 6))):   # buildings / trees outside
            bx, bw = int(rng.integers(0, ww)), int(rng.integers(ww // 8, ww // 2))
            by = int(rng.integers(wh // 3, wh))
            cv2.rectangle(win, (bx, by), (bx + bw, wh - 1), _random_colour(rng, 60, 180), -1)
        cv2.line(win, (ww // 2, 0), (ww // 2, wh - 1), (240, 240, 240), 4)
        cv2.line(win, (0, wh // 2), (ww - 1, wh // 2), (240, 240, 240), 4)
        _framed(tex, x0 + (w - ww) // 2, top, win, 6, (245, 245, 245))
    elif kind == "sign":
        sw, sh = int(0.3 * ppm), int(0.2 * ppm)
        sign = np.empty((sh, sw, 3), np.uint8)
        sign[:] = (60, 160, 40) if rng.random() < 0.5 else (40, 40, 200)
        cv2.rectangle(sign, (sw // 5, sh // 4), (sw * 4 // 5, sh * 3 // 4), (250, 250, 250), 3)
        cv2.arrowedLine(sign, (sw // 4, sh // 2), (sw * 3 // 4, sh // 2), (250, 250, 250), 3)
        _framed(tex, x0 + (w - sw) // 2, row(2.05), sign, 1, (220, 220, 220))
        # a light switch and a socket below it
        cv2.rectangle(tex, (x0 + w // 2 - 4, row(1.1)), (x0 + w // 2 + 4, row(1.0)), (235, 235, 235), -1)
        cv2.rectangle(tex, (x0 + w // 2 - 4, row(0.35)), (x0 + w // 2 + 4, row(0.27)), (235, 235, 235), -1)
    else:   # cabinet
        cw = min(w, int(rng.uniform(0.8, 1.5) * ppm))
        top, bottom = row(rng.uniform(0.75, 1.05)), row(0.0)
        cab = np.empty((bottom - top, cw, 3), np.uint8)
        col = _random_colour(rng, 60, 230)
        cab[:] = col
        doors = int(rng.integers(2, 4))
        for k in range(doors):
            xa, xb = k * cw // doors + 3, (k + 1) * cw // doors - 3
            cv2.rectangle(cab, (xa, 6), (xb, cab.shape[0] - 6), _shade(col, 0.75), 2)
            cv2.circle(cab, ((xa + xb) // 2, 16), 3, (50, 50, 50), -1)
        _framed(tex, x0 + (w - cw) // 2, top, cab, 2, _shade(col, 0.6))


def _wallpaper(tex: np.ndarray, ppm: float, rng: np.random.Generator, base) -> None:
    """A repeating pattern in a shade of the paint: stripes, dots, diamonds or flowers."""
    H, W = tex.shape[:2]
    kind = int(rng.integers(0, 4))
    step = int(rng.uniform(0.08, 0.2) * ppm)
    other = np.array(_random_colour(rng, 60, 230), np.float32) * 0.5 + np.asarray(base, np.float32) * 0.5
    c = tuple(float(v) for v in other)
    if kind == 0:
        width = max(2, int(step * rng.uniform(0.2, 0.5)))
        for x in range(0, W, step):
            tex[:, x:x + width] = other
    elif kind == 1:
        r = max(2, step // 5)
        for j, y in enumerate(range(step // 2, H, step)):
            for x in range(step // 2 + (step // 2) * (j % 2), W, step):
                cv2.circle(tex, (x, y), r, c, -1, cv2.LINE_AA)
    elif kind == 2:
        for j, y in enumerate(range(0, H + step, step)):
            for x in range((step // 2) * (j % 2), W + step, step):
                pts = np.array([[x, y - step // 3], [x + step // 4, y], [x, y + step // 3],
                                [x - step // 4, y]], np.int32)
                cv2.fillPoly(tex, [pts], c, cv2.LINE_AA)
    else:
        for j, y in enumerate(range(step, H, 2 * step)):
            for x in range(step + step * (j % 2), W, 2 * step):
                for a in range(5):
                    ang = a * 2 * math.pi / 5
                    cv2.circle(tex, (int(x + step * 0.3 * math.cos(ang)), int(y + step * 0.3 * math.sin(ang))),
                               max(2, step // 6), c, -1, cv2.LINE_AA)


def wall_texture(length: float, height: float, ppm: float, rng: np.random.Generator,
                 style: str, paint) -> np.ndarray:
    W = max(4, int(math.ceil(length * ppm)))
    H = int(round(height * ppm))
    base = np.array(paint, np.float32)
    if style == "brick":
        tex = np.empty((H, W, 3), np.float32)
        tex[:] = (120, 130, 150)   # mortar
        bh, bw = int(0.075 * ppm), int(0.225 * ppm)
        col = np.array(_random_colour(rng, 40, 170), np.float32)
        for r, y in enumerate(range(H - 1, 0, -(bh + 2))):
            off = (bw // 2) * (r % 2)
            for x in range(-off, W, bw + 2):
                c = col * float(rng.uniform(0.8, 1.2))
                cv2.rectangle(tex, (x, max(0, y - bh)), (x + bw - 1, y - 1), tuple(float(v) for v in c), -1)
        tex *= (1 + 0.08 * noise(H, W, rng, ((2, 1.0), (8, 0.6))))[..., None]
    else:
        tex = np.empty((H, W, 3), np.float32)
        tex[:] = base
        tex *= (1 + 0.09 * noise(H, W, rng, ((2, 0.6), (9, 0.7), (40, 1.0), (120, 0.8))))[..., None]
        if style == "paper":
            _wallpaper(tex, ppm, rng, base)
        elif style == "panel":
            top = int(round((height - rng.uniform(0.9, 1.2)) * ppm))
            wood = np.array(_random_colour(rng, 50, 170), np.float32)
            panel = np.empty((H - top, W, 3), np.float32)
            panel[:] = wood
            grain = noise(H - top, W, rng, ((1, 0.4), (3, 0.4), (30, 1.0)))
            panel *= (1 + 0.15 * grain)[..., None]
            step = int(rng.uniform(0.1, 0.2) * ppm)
            for x in range(0, W, step):
                cv2.line(panel, (x, 0), (x, panel.shape[0] - 1), tuple(float(v) for v in wood * 0.6), 2)
            tex[top:] = panel
            cv2.rectangle(tex, (0, top - 4), (W - 1, top + 2), tuple(float(v) for v in wood * 0.7), -1)
        elif style == "tile":
            top = int(round((height - rng.uniform(1.2, 1.6)) * ppm))
            ts = int(rng.uniform(0.12, 0.2) * ppm)
            tcol = np.array(_random_colour(rng, 120, 240), np.float32)
            for y in range(H - 1, top, -ts):
                for x in range(0, W, ts):
                    c = tcol * float(rng.uniform(0.88, 1.08))
                    cv2.rectangle(tex, (x + 1, max(top, y - ts + 1)), (x + ts - 2, y - 1),
                                  tuple(float(v) for v in c), -1)
                    tex[max(top, y - ts + 1):y, x] = tcol * 0.55
                tex[max(top, y - ts):y - ts + 2] = tcol * 0.55
        elif rng.random() < 0.4:   # a dado rail with a darker lower half
            top = int(round((height - rng.uniform(0.85, 1.0)) * ppm))
            tex[top:] *= float(rng.uniform(0.7, 0.88))
            cv2.rectangle(tex, (0, top - 3), (W - 1, top + 3), tuple(float(v) for v in base * 0.6), -1)
    # flecks in the paint (stucco, dirt, pin holes): small blobs FAST finds from 1 to 5 m
    tex *= (1.0 + specks(H, W, rng, float(rng.uniform(0.004, 0.008)), 0.13))[..., None]
    # skirting board
    sk = int(rng.uniform(0.07, 0.12) * ppm)
    tex[H - sk:] = np.array(_random_colour(rng, 30, 120), np.float32)
    tex = np.clip(tex, 0, 255).astype(np.uint8)
    # things on the wall, one every metre or so, never overlapping
    x = int(rng.uniform(0.1, 0.6) * ppm)
    while x < W - int(0.4 * ppm):
        w = int(rng.uniform(0.45, 1.3) * ppm)
        if x + w > W - int(0.1 * ppm):
            break
        if rng.random() < 0.92:
            _item(tex, x, x + w, ppm, rng, paint)
        x += w + int(rng.uniform(0.25, 1.0) * ppm)
    return tex


def floor_texture(labels: np.ndarray, ppm_ratio: int, rng: np.random.Generator, res: float,
                  styles: Dict[int, str]) -> np.ndarray:
    """The floor over the raster ``labels`` (cells of ``res`` metres), ``ppm_ratio`` texels
    per cell; each region gets its material."""
    h, w = labels.shape
    H, W = h * ppm_ratio, w * ppm_ratio
    ppm = ppm_ratio / res
    big = cv2.resize(labels, (W, H), interpolation=cv2.INTER_NEAREST)
    tex = np.zeros((H, W, 3), np.float32)
    yy, xx = np.mgrid[0:H, 0:W].astype(np.float32)
    for region in sorted(styles):
        mask = big == region
        if not np.any(mask):
            continue
        rows, cols = np.nonzero(mask)
        r0, r1, c0, c1 = rows.min(), rows.max() + 1, cols.min(), cols.max() + 1
        sub = tex[r0:r1, c0:c1]
        m = mask[r0:r1, c0:c1]
        X = xx[r0:r1, c0:c1] / ppm
        Z = yy[r0:r1, c0:c1] / ppm
        sh = sub.shape[:2]
        style = styles[region]
        if style == "tiles":
            size = float(rng.uniform(0.3, 0.6))
            c0_ = np.array(_random_colour(rng, 90, 220), np.float32)
            c1_ = c0_ * float(rng.uniform(0.6, 0.9)) if rng.random() < 0.5 else c0_
            ix, iz = np.floor(X / size).astype(np.int32), np.floor(Z / size).astype(np.int32)
            checker = ((ix + iz) % 2).astype(np.float32)[..., None]
            jitter = ((ix * 7919 + iz * 104729) % 97).astype(np.float32)[..., None] / 97.0
            img = c0_ * (1 - checker) + c1_ * checker
            img *= (0.92 + 0.16 * jitter)
            fx, fz = X / size - ix, Z / size - iz
            grout = (np.minimum(np.minimum(fx, 1 - fx), np.minimum(fz, 1 - fz)) * size < 0.006)
            img[grout] = c0_ * 0.45
            img *= (1 + 0.05 * noise(sh[0], sh[1], rng, ((2, 0.5), (20, 1.0))))[..., None]
        elif style == "wood":
            plank = float(rng.uniform(0.1, 0.2))
            plen = float(rng.uniform(0.8, 1.6))
            along_x = rng.random() < 0.5
            A, B = (X, Z) if along_x else (Z, X)
            ib = np.floor(B / plank).astype(np.int32)
            ia = np.floor((A + (ib * 0.37 % 1.0) * plen) / plen).astype(np.int32)
            col = np.array(_random_colour(rng, 40, 150), np.float32) * np.array([0.6, 0.8, 1.0], np.float32)
            shade = 0.8 + 0.4 * (((ia * 31 + ib * 17) % 23).astype(np.float32) / 23.0)
            grain = noise(sh[0], sh[1], rng, ((1, 0.3), (3, 0.6), (12, 0.6)))
            img = col * (shade * (1 + 0.2 * grain))[..., None]
            fb = B / plank - ib
            fa = (A + (ib * 0.37 % 1.0) * plen) / plen - ia
            seam = (np.minimum(fb, 1 - fb) * plank < 0.004) | (np.minimum(fa, 1 - fa) * plen < 0.004)
            img[seam] *= 0.5
        elif style == "carpet":
            col = np.array(_random_colour(rng, 50, 170), np.float32)
            n1 = noise(sh[0], sh[1], rng, ((1, 1.0), (2, 0.7), (25, 0.8), (90, 1.0)))
            img = col * (1 + 0.45 * n1)[..., None]
            # a pattern of darker squares (a rug)
            size = float(rng.uniform(0.5, 1.0))
            ix, iz = np.floor(X / size).astype(np.int32), np.floor(Z / size).astype(np.int32)
            img[((ix + 2 * iz) % 5) == 0] *= 0.8
        else:   # concrete with stains and speckles
            col = np.array(_random_colour(rng, 110, 180), np.float32)
            n1 = noise(sh[0], sh[1], rng, ((1, 0.8), (4, 0.5), (40, 1.0), (160, 1.4)))
            img = col * (1 + 0.3 * n1)[..., None]
            spots = rng.random(sh) < 0.004
            img[spots] *= 0.55
        sub[m] = img[m]
    return np.clip(tex, 0, 255).astype(np.uint8)


def ceiling_texture(labels: np.ndarray, ppm_ratio: int, res: float, lamps: Dict[int, np.ndarray],
                    origin: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    h, w = labels.shape
    H, W = h * ppm_ratio, w * ppm_ratio
    ppm = ppm_ratio / res
    tex = np.empty((H, W, 3), np.float32)
    tex[:] = (228, 230, 232)
    tex *= (1 + 0.05 * noise(H, W, rng, ((1, 0.5), (10, 1.0))))[..., None]
    size = float(rng.uniform(0.5, 0.65))
    step = size * ppm
    for x in np.arange(0, W, step):
        cv2.line(tex, (int(x), 0), (int(x), H - 1), (160, 165, 170), 1)
    for y in np.arange(0, H, step):
        cv2.line(tex, (0, int(y)), (W - 1, int(y)), (160, 165, 170), 1)
    for pts in lamps.values():
        for p in pts:
            c = (np.asarray(p) - origin) * ppm
            half = np.array([0.3, 0.3]) * ppm if rng.random() < 0.6 else np.array([0.6, 0.15]) * ppm
            a, b = (c - half).astype(int), (c + half).astype(int)
            cv2.rectangle(tex, tuple(int(v) for v in a), tuple(int(v) for v in b), (252, 252, 252), -1)
            cv2.rectangle(tex, tuple(int(v) for v in a), tuple(int(v) for v in b), (120, 120, 120), 2)
    return np.clip(tex, 0, 255).astype(np.uint8)


def floor_light(points: np.ndarray, lamps: np.ndarray, height: float) -> np.ndarray:
    """Irradiance-like light on the floor at ``points`` (n, 2) from ceiling lamps."""
    e = np.zeros(len(points), np.float32)
    for p in lamps:
        d2 = np.sum((points - p[None, :]) ** 2, axis=1) + height * height
        e += (height ** 3) / d2 ** 1.5
    return e


def light_factor(e: np.ndarray) -> np.ndarray:
    """Texture multiplier from baked light: dim corners, bright under the lamps."""
    return np.clip(0.5 + 0.65 * e, 0.45, 1.25).astype(np.float32)


def wall_light(a: np.ndarray, b: np.ndarray, normal: np.ndarray, n_cols: int, n_rows: int,
               ppm: float, height: float, lamps: np.ndarray) -> np.ndarray:
    """The light factor over a wall texture (rows from the ceiling down), on a coarse grid
    resized to (n_rows, n_cols)."""
    gc, gr = max(2, n_cols // 8), max(2, n_rows // 8)
    s = (np.arange(gc) + 0.5) / gc * (n_cols / ppm)
    y_up = height - (np.arange(gr) + 0.5) / gr * (n_rows / ppm)   # height above the floor
    d = (b - a) / max(1e-9, np.linalg.norm(b - a))
    pts = a[None, :] + s[:, None] * d[None, :]
    e = np.zeros((gr, gc), np.float32)
    for p in lamps:
        vx = p[None, :] - pts                       # (gc, 2) floor offset to the lamp
        cos_n = np.clip(vx @ normal, 0, None)       # lamp in front of the wall only
        dy = height - y_up                          # lamp above the point
        dist2 = np.sum(vx * vx, axis=1)[None, :] + dy[:, None] ** 2
        e += (1.6 * height ** 2) * (cos_n[None, :] + 0.25 * dy[:, None]) / dist2 ** 1.5
    f = light_factor(0.15 + e)
    return cv2.resize(f, (n_cols, n_rows), interpolation=cv2.INTER_LINEAR)
