"""Train the shipped ORB vocabularies (``data/orb_vocabulary.npz`` for 31-pixel patches,
``data/orb_vocabulary_patch23.npz`` for 23).

Training images, none from the KITTI evaluation sequence: every 8th frame of OpenCV's
``vtest.avi`` (pedestrians, indoor/outdoor street scene), the Balbianello photos that ship
with GTSAM, matplotlib's and Ultralytics' sample images when present, and procedurally
generated noise/blob textures.

    python -m rescue_vslam.tools.train_vocabulary [--video PATH] [--out PATH] [--words K]
        [--coarse C] [--patch-size P] [--edge-threshold E]

The descriptors are taken with the ORB patch and border of ``config/slam.yaml`` unless given:
a vocabulary only serves descriptors of the patch it was trained on (it records it). The
shipped 31-pixel file predates the border option and was trained with OpenCV's default border
(31, ``--patch-size 31 --edge-threshold 31``); the 23-pixel one with ``--edge-threshold 14``.
"""

import argparse
import glob
import os
import sys
from typing import List

import cv2
import numpy as np

from rescue_vslam.params.loader import load_params
from rescue_vslam.slam.place_recognition import idf_over, shipped_vocabulary, train_vocabulary


def _orb_descriptors(img: np.ndarray, orb) -> np.ndarray:
    gray = img if img.ndim == 2 else cv2.cvtColor(img, cv2.COLOR_BGR2GRAY)
    _, d = orb.detectAndCompute(gray, None)
    return d if d is not None else np.zeros((0, 32), dtype=np.uint8)


def _textures(n: int, rng: np.random.Generator) -> List[np.ndarray]:
    out = []
    for _ in range(n):
        img = np.zeros((480, 640), dtype=np.float32)
        for s in (2, 6, 18):
            noise = rng.random((480 // s + 1, 640 // s + 1)).astype(np.float32)
            img += cv2.resize(noise, (640, 480), interpolation=cv2.INTER_CUBIC)[:480, :640]
        for _ in range(30):
            c = (int(rng.integers(0, 640)), int(rng.integers(0, 480)))
            cv2.circle(img, c, int(rng.integers(4, 40)), float(rng.random() * 3), -1)
        img = cv2.normalize(img, None, 0, 255, cv2.NORM_MINMAX).astype(np.uint8)
        out.append(img)
    return out


def collect(video: str, seed: int = 0, patch_size: int = 31, edge_threshold: int = 19
            ) -> List[np.ndarray]:
    orb = cv2.ORB_create(nfeatures=1500, fastThreshold=12, patchSize=patch_size,
                         edgeThreshold=edge_threshold)
    sets = []
    cap = cv2.VideoCapture(video)
    i = 0
    while True:
        ok, img = cap.read()
        if not ok:
            break
        if i % 8 == 0:
            sets.append(_orb_descriptors(img, orb))
        i += 1
    cap.release()
    images = []
    try:
        import gtsam
        images += glob.glob(os.path.join(os.path.dirname(gtsam.__file__), "Data", "**", "*.jpg"),
                            recursive=True)
    except ImportError:
        pass
    try:
        import matplotlib
        images += glob.glob(os.path.join(matplotlib.get_data_path(), "sample_data", "*.jpg"))
        images += glob.glob(os.path.join(matplotlib.get_data_path(), "sample_data", "*.png"))
    except ImportError:
        pass
    try:
        import ultralytics
        images += glob.glob(os.path.join(os.path.dirname(ultralytics.__file__), "assets", "*.jpg"))
    except ImportError:
        pass
    for path in sorted(images):
        img = cv2.imread(path, cv2.IMREAD_GRAYSCALE)
        if img is not None and min(img.shape) >= 100:
            sets.append(_orb_descriptors(img, orb))
    for img in _textures(20, np.random.default_rng(seed)):
        sets.append(_orb_descriptors(img, orb))
    return [s for s in sets if len(s)]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--video", default=os.path.join(os.path.dirname(__file__), "..", "..", "..",
                                                    "..", "shared", "data", "vtest.avi"))
    ap.add_argument("--out", default=None,
                    help="default: the shipped file for the patch size")
    ap.add_argument("--words", type=int, default=1000)
    ap.add_argument("--coarse", type=int, default=16,
                    help="coarse centres above the words (0: a flat vocabulary)")
    ap.add_argument("--max-descriptors", type=int, default=120000)
    defaults = load_params()
    ap.add_argument("--patch-size", type=int, default=defaults.orb_patch_size)
    ap.add_argument("--edge-threshold", type=int, default=defaults.orb_edge_threshold)
    args = ap.parse_args(argv)
    if args.out is None:
        args.out = shipped_vocabulary(args.patch_size)
    sets = collect(args.video, patch_size=args.patch_size, edge_threshold=args.edge_threshold)
    rng = np.random.default_rng(1)
    total = sum(len(s) for s in sets)
    if total > args.max_descriptors:
        frac = args.max_descriptors / total
        sets_sub = [s[rng.random(len(s)) < frac] for s in sets]
    else:
        sets_sub = sets
    vocab = train_vocabulary(sets_sub, k=args.words, iterations=10, coarse=args.coarse)
    vocab.idf = idf_over(vocab, sets)  # over the full image sets, not the subsample
    vocab.patch_size = args.patch_size
    vocab.save(args.out)
    print("vocabulary: %d words under %d coarse centres from %d images (%d descriptors of "
          "%d-pixel ORB patches) -> %s" % (len(vocab), 0 if vocab.coarse is None
                                           else len(vocab.coarse), len(sets), total,
                                           args.patch_size, args.out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
