"""A small ROS-free renderer for tests: a textured box room (walls, floor, ceiling with
multi-scale noise and blob textures, so ORB finds corners) seen by a moving pinhole camera,
rendered by ray casting with numpy + cv2.remap, with exact ground-truth poses.

World frame: x right, y down, z forward (the camera's own convention at the identity pose).
Sequences: a straight run, a loop that returns to its start, a run with a blackout."""

from typing import List, NamedTuple, Optional, Tuple

import cv2
import numpy as np

WIDTH, HEIGHT = 512, 384
FX = FY = 340.0
CX, CY = 255.5, 191.5
K = np.array([[FX, 0, CX], [0, FY, CY], [0, 0, 1.0]])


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


def room(seed: int = 0, half: float = 6.0, half_h: float = 1.8, ppm: float = 90.0) -> List[Plane]:
    rng = np.random.default_rng(seed)
    ex, ey, ez = np.eye(3)
    specs = [
        (np.array([-half, -half_h, half]), ex, ey, (2 * half, 2 * half_h)),     # front wall z=+h
        (np.array([half, -half_h, -half]), -ex, ey, (2 * half, 2 * half_h)),    # back wall z=-h
        (np.array([-half, -half_h, -half]), ez, ey, (2 * half, 2 * half_h)),    # left wall x=-h
        (np.array([half, -half_h, half]), -ez, ey, (2 * half, 2 * half_h)),     # right wall x=+h
        (np.array([-half, half_h, -half]), ex, ez, (2 * half, 2 * half)),       # floor y=+h
        (np.array([-half, -half_h, -half]), ex, ez, (2 * half, 2 * half)),      # ceiling y=-h
    ]
    planes = []
    for o, u, v, size in specs:
        tex = make_texture(int(size[0] * ppm), int(size[1] * ppm), rng)
        planes.append(Plane(o, u, v, size, tex, ppm))
    return planes


def render(planes: List[Plane], T_wc: np.ndarray, noise: float = 0.0,
           rng: Optional[np.random.Generator] = None) -> np.ndarray:
    """Grey image seen by a camera at camera-to-world pose T_wc."""
    u, v = np.meshgrid(np.arange(WIDTH, dtype=np.float32), np.arange(HEIGHT, dtype=np.float32))
    R = T_wc[:3, :3].astype(np.float32)
    xn, yn = (u - CX) / FX, (v - CY) / FY
    rx = R[0, 0] * xn + R[0, 1] * yn + R[0, 2]
    ry = R[1, 0] * xn + R[1, 1] * yn + R[1, 2]
    rz = R[2, 0] * xn + R[2, 1] * yn + R[2, 2]
    C = T_wc[:3, 3]
    depth = np.full((HEIGHT, WIDTH), np.inf, dtype=np.float32)
    out = np.zeros((HEIGHT, WIDTH), dtype=np.float32)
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


def look_pose(position: np.ndarray, yaw: float, pitch: float = 0.0) -> np.ndarray:
    """Camera-to-world pose at ``position`` looking along yaw (about -y... the world y axis)."""
    cy, sy = np.cos(yaw), np.sin(yaw)
    Ry = np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
    cp, sp = np.cos(pitch), np.sin(pitch)
    Rx = np.array([[1, 0, 0], [0, cp, -sp], [0, sp, cp]])
    T = np.eye(4)
    T[:3, :3] = Ry @ Rx
    T[:3, 3] = position
    return T


class Sequence(NamedTuple):
    images: List[np.ndarray]
    poses: np.ndarray  # (N, 4, 4) camera-to-world ground truth
    blank: List[int]   # indices of blanked frames


def straight_poses(n: int = 50) -> np.ndarray:
    s = np.linspace(0.0, 1.0, n)
    pos = np.stack([-2.0 + 3.0 * s, 0.15 * np.sin(2 * np.pi * s), -2.0 + 1.5 * s], axis=1)
    return np.array([look_pose(p, 0.25 * np.sin(np.pi * si)) for p, si in zip(pos, s)])


def loop_poses(n: int = 130, radius: float = 2.5, overlap: float = 0.12) -> np.ndarray:
    """A circle looking outwards, ending past its start (so the start is seen again)."""
    ang = np.linspace(0.0, 2 * np.pi * (1.0 + overlap), n)
    out = []
    for a in ang:
        pos = np.array([radius * np.sin(a), 0.1 * np.sin(3 * a), radius * np.cos(a)])
        out.append(look_pose(pos, a))
    return np.array(out)


def make_sequence(poses: np.ndarray, seed: int = 0, noise: float = 2.0,
                  blank: Tuple[int, ...] = ()) -> Sequence:
    planes = room(seed)
    rng = np.random.default_rng(seed + 1000)
    images = []
    for i, T in enumerate(poses):
        if i in blank:
            images.append(np.zeros((HEIGHT, WIDTH), dtype=np.uint8))
        else:
            images.append(render(planes, T, noise, rng))
    return Sequence(images, poses, list(blank))


def write_sequence(seq: Sequence, folder: str) -> None:
    import os
    os.makedirs(os.path.join(folder, "image_l"), exist_ok=True)
    for i, img in enumerate(seq.images):
        cv2.imwrite(os.path.join(folder, "image_l", "%06d.png" % i), img)
    with open(os.path.join(folder, "poses.txt"), "w") as handle:
        for T in seq.poses:
            handle.write(" ".join("%.9e" % v for v in T[:3].ravel()) + "\n")
    with open(os.path.join(folder, "calib.txt"), "w") as handle:
        P = np.c_[K, np.zeros(3)]
        handle.write("P0: " + " ".join("%.6e" % v for v in P.ravel()) + "\n")
