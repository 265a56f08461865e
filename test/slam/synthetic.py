"""A small ROS-free renderer for tests: a textured box room (walls, floor, ceiling with
multi-scale noise and blob textures, so ORB finds corners) seen by a moving pinhole camera,
rendered by ray casting (``bench/planeworld.py``), with exact ground-truth poses.

World frame: x right, y down, z forward (the camera's own convention at the identity pose).
Sequences: a straight run, a loop that returns to its start, a run with a blackout."""

from typing import List, NamedTuple, Optional, Tuple

import cv2
import numpy as np

from bench import planeworld
from bench.planeworld import Plane, make_texture  # noqa: F401  (the helpers' names)

WIDTH, HEIGHT = 512, 384
FX = FY = 340.0
CX, CY = 255.5, 191.5
K = np.array([[FX, 0, CX], [0, FY, CY], [0, 0, 1.0]])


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
    """Grey image seen by this module's camera at camera-to-world pose T_wc."""
    return planeworld.render(planes, T_wc, (WIDTH, HEIGHT), (FX, FY, CX, CY), noise, rng)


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
