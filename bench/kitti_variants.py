"""Sequences the SLAM was never tuned on, made from the real KITTI clip: the same images played
backwards, mirrored, cropped to a narrower field of view, downscaled, with another gamma and
sensor noise, at 5 Hz, and combinations. Each variant is written as a KITTI-style folder
(``image_l/``, ``calib.txt`` with P0, ``poses.txt`` ground truth transformed to match), so the
benchmark runs it through exactly the ``./rescue slam`` code path.

Geometry of the transforms (pinhole, pixel centres at integers):
- mirror: u' = W - 1 - u, so cx' = W - 1 - cx; the world seen is reflected by M = diag(-1, 1, 1),
  camera-to-world poses become M T M (a proper rotation again);
- crop by x0 pixels on both sides: cx' = cx - x0;
- scale to W' x H' (``cv2.INTER_AREA``), s = W'/W: fx' = s fx, cx' = (cx + 0.5) s - 0.5
  (y likewise with H'/H);
- reverse / 5 Hz: frames re-indexed, each keeps its own ground-truth pose.
"""

import contextlib
import os
import tempfile
from typing import Dict, Iterator, List, NamedTuple, Tuple

import cv2
import numpy as np

MIRROR = np.diag([-1.0, 1.0, 1.0, 1.0])

# name -> transforms applied in this order: frame selection, mirror, crop, scale, photometric,
# dither
VARIANTS = ("reverse", "mirror", "crop", "small", "photo", "5hz", "reverse+5hz",
            "reverse+mirror", "mirror+crop+photo", "reverse+small+photo")
KNOWN_PARTS = ("reverse", "mirror", "crop", "small", "photo", "5hz", "dither")
# "dither" (+-1 grey level, uniform, seeded) changes nothing a person would see: runs of the same
# clip with different seeds show how far a single run's ATE is from the typical one
DITHER_SEEDS = tuple(range(1, 21))
CROP_PX = 150        # pixels cut from each side: 1226 -> 926 wide, 82 -> 66 degrees of view
SMALL_SCALE = 0.75   # 1226x370 -> 920x278
PHOTO_GAMMA = 0.6    # brighter shadows, flatter highlights
PHOTO_NOISE = 4.0    # grey levels, Gaussian, fixed seed


class Intrinsics(NamedTuple):
    fx: float
    fy: float
    cx: float
    cy: float


def parts_of(name: str) -> List[str]:
    parts = name.split("+")
    unknown = [p for p in parts if p not in KNOWN_PARTS]
    if unknown:
        raise ValueError("unknown variant part %r (known: %s)" % (unknown[0], ", ".join(KNOWN_PARTS)))
    return parts


def frame_order(n: int, parts: List[str]) -> List[int]:
    order = list(range(n))
    if "reverse" in parts:
        order = order[::-1]
    if "5hz" in parts:
        order = order[::2]
    return order


def transform_intrinsics(k: Intrinsics, width: int, height: int, parts: List[str]
                         ) -> Tuple[Intrinsics, int, int]:
    fx, fy, cx, cy = k
    if "mirror" in parts:
        cx = width - 1 - cx
    if "crop" in parts:
        cx -= CROP_PX
        width -= 2 * CROP_PX
    if "small" in parts:
        new_w, new_h = scaled_size(width, height)
        sx, sy = new_w / width, new_h / height  # the factors cv2.resize applies to that size
        fx, fy = fx * sx, fy * sy
        cx, cy = (cx + 0.5) * sx - 0.5, (cy + 0.5) * sy - 0.5
        width, height = new_w, new_h
    return Intrinsics(fx, fy, cx, cy), width, height


def scaled_size(width: int, height: int) -> Tuple[int, int]:
    return int(round(width * SMALL_SCALE)), int(round(height * SMALL_SCALE))


def transform_pose(T_wc: np.ndarray, parts: List[str]) -> np.ndarray:
    """Camera-to-world 4x4 in the variant's world (only the mirror changes it)."""
    return MIRROR @ T_wc @ MIRROR if "mirror" in parts else T_wc.copy()


def transform_image(img: np.ndarray, parts: List[str], rng: np.random.Generator) -> np.ndarray:
    if "mirror" in parts:
        img = img[:, ::-1]
    if "crop" in parts:
        img = img[:, CROP_PX:img.shape[1] - CROP_PX]
    if "small" in parts:
        h, w = img.shape[:2]
        img = cv2.resize(np.ascontiguousarray(img), scaled_size(w, h), interpolation=cv2.INTER_AREA)
    if "photo" in parts:
        lut = 255.0 * (np.arange(256) / 255.0) ** PHOTO_GAMMA
        noisy = lut[img] + rng.normal(0.0, PHOTO_NOISE, img.shape)
        img = np.clip(np.rint(noisy), 0, 255).astype(np.uint8)
    if "dither" in parts:
        img = np.clip(img.astype(np.int16) + rng.integers(-1, 2, img.shape), 0, 255).astype(np.uint8)
    return np.ascontiguousarray(img)


def make_variant(src: str, name: str, out_dir: str, seed: int = 0) -> Dict[str, str]:
    """Write variant ``name`` of the KITTI-style folder ``src`` into ``out_dir``; returns the
    paths ``images``, ``calib`` and ``poses`` to give ``run_slam``."""
    from rescue_vslam.slam.camera import load_calibration
    from rescue_vslam.slam.evaluation import read_kitti_poses
    parts = parts_of(name)
    files = sorted(f for f in os.listdir(os.path.join(src, "image_l")) if f.endswith(".png"))
    gt = read_kitti_poses(os.path.join(src, "poses.txt"))
    cam = load_calibration(os.path.join(src, "calib.txt"))
    k = Intrinsics(cam.fx, cam.fy, cam.cx, cam.cy)
    first = cv2.imread(os.path.join(src, "image_l", files[0]), cv2.IMREAD_GRAYSCALE)
    k2, _, _ = transform_intrinsics(k, first.shape[1], first.shape[0], parts)
    images = os.path.join(out_dir, "image_l")
    os.makedirs(images, exist_ok=True)
    rng = np.random.default_rng(seed)
    poses = []
    for j, i in enumerate(frame_order(min(len(files), len(gt)), parts)):
        img = cv2.imread(os.path.join(src, "image_l", files[i]), cv2.IMREAD_GRAYSCALE)
        cv2.imwrite(os.path.join(images, "%06d.png" % j), transform_image(img, parts, rng))
        poses.append(transform_pose(gt[i], parts))
    calib = os.path.join(out_dir, "calib.txt")
    P0 = np.array([[k2.fx, 0.0, k2.cx, 0.0], [0.0, k2.fy, k2.cy, 0.0], [0.0, 0.0, 1.0, 0.0]])
    with open(calib, "w") as handle:  # P0 only: the other cameras' matrices would be stale
        handle.write("P0: " + " ".join("%.12e" % v for v in P0.ravel()) + "\n")
    poses_path = os.path.join(out_dir, "poses.txt")
    with open(poses_path, "w") as handle:
        for T in poses:
            handle.write(" ".join("%.9e" % v for v in T[:3].ravel()) + "\n")
    return {"images": images, "calib": calib, "poses": poses_path}


@contextlib.contextmanager
def variant_in_temp_folder(src: str, name: str, seed: int = 0) -> Iterator[Dict[str, str]]:
    """:func:`make_variant` into a temporary folder, removed afterwards."""
    with tempfile.TemporaryDirectory(prefix="kitti_variant_") as tmp:
        yield make_variant(src, name, tmp, seed)
