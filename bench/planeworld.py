"""A textured plane world rendered by ray casting (numpy + cv2.remap) with exact ground
truth, shared by the SLAM test helpers (``test/slam/synthetic.py``) and the loop-closure
sequences (``bench/loop_sets.py``): planes with multi-scale noise and blob textures (so ORB
finds corners) seen by a pinhole camera given as ``size`` (width, height) and ``intrinsics``
(fx, fy, cx, cy). World frame: x right, y down, z forward."""

from typing import List, NamedTuple, Optional, Tuple

import cv2
import numpy as np


class Plane(NamedTuple):
    origin: np.ndarray
    u: np.ndarray
    v: np.ndarray
    size: Tuple[float, float]
    texture: np.ndarray
    ppm: float  # texture pixels per metre


def make_texture(w: int, h: int, rng: np.random.Generator) -> np.ndarray:
    img = np.zeros((h, w), dtype=np.float32)
    for s, a in ((3, 1.0), (9, 1.0), (27, 1.5)):
        noise = rng.random((h // s + 2, w // s + 2)).astype(np.float32)
        img += a * cv2.resize(noise, (w, h), interpolation=cv2.INTER_CUBIC)
    for _ in range(int(w * h / 4000)):
        c = (int(rng.integers(0, w)), int(rng.integers(0, h)))
        r = int(rng.integers(3, 25))
        val = float(rng.random() * 4.0)
        if rng.random() < 0.5:
            cv2.circle(img, c, r, val, -1)
        else:
            cv2.rectangle(img, (c[0] - r, c[1] - r), (c[0] + r, c[1] + int(r * 0.7)), val, -1)
    img = cv2.GaussianBlur(img, (0, 0), 0.8)
    return cv2.normalize(img, None, 10, 245, cv2.NORM_MINMAX).astype(np.uint8)


def render(planes: List[Plane], T_wc: np.ndarray, size: Tuple[int, int],
           intrinsics: Tuple[float, float, float, float], noise: float = 0.0,
           rng: Optional[np.random.Generator] = None) -> np.ndarray:
    """Grey image seen by a camera at camera-to-world pose T_wc (noise: sigma in grey
    levels, drawn from ``rng``, default seed 0)."""
    width, height = size
    fx, fy, cx, cy = intrinsics
    u, v = np.meshgrid(np.arange(width, dtype=np.float32), np.arange(height, dtype=np.float32))
    R = T_wc[:3, :3].astype(np.float32)
    xn, yn = (u - cx) / fx, (v - cy) / fy
    rx = R[0, 0] * xn + R[0, 1] * yn + R[0, 2]
    ry = R[1, 0] * xn + R[1, 1] * yn + R[1, 2]
    rz = R[2, 0] * xn + R[2, 1] * yn + R[2, 2]
    C = T_wc[:3, 3]
    depth = np.full((height, width), np.inf, dtype=np.float32)
    out = np.zeros((height, width), dtype=np.float32)
    for pl in planes:
        n = np.cross(pl.u, pl.v)
        denom = rx * n[0] + ry * n[1] + rz * n[2]
        with np.errstate(divide="ignore", invalid="ignore"):
            t = np.float32((pl.origin - C) @ n) / denom
        d0 = C - pl.origin
        du, dv = pl.u.astype(np.float32), pl.v.astype(np.float32)
        a = np.float32(d0 @ pl.u) + t * (rx * du[0] + ry * du[1] + rz * du[2])
        b = np.float32(d0 @ pl.v) + t * (rx * dv[0] + ry * dv[1] + rz * dv[2])
        with np.errstate(invalid="ignore"):
            hit = ((t > 0.05) & (a >= 0) & (a < pl.size[0]) & (b >= 0) & (b < pl.size[1])
                   & (t < depth))
        if not np.any(hit):
            continue
        mx = (a * pl.ppm).astype(np.float32)
        my = (b * pl.ppm).astype(np.float32)
        mx[~hit] = -10
        my[~hit] = -10
        img = cv2.remap(pl.texture, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT)
        out[hit] = img[hit]
        depth[hit] = t[hit]
    if noise > 0:
        rng = rng or np.random.default_rng(0)
        out = out + rng.normal(0.0, noise, out.shape)
    return np.clip(out, 0, 255).astype(np.uint8)


__all__ = ["Plane", "make_texture", "render"]
