#!/usr/bin/env python3
"""Regenerates the README's pictures in bench/figures/ from a real vtest.avi frame (frame 100)
with a hand-drawn obstacle mask, and the SLAM top view on the KITTI frames:
./rescue env python bench/make_figures.py"""

import os
import sys
import tempfile

import cv2
import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
sys.path.insert(0, os.path.join(ROOT, "src"))

from rescue_vslam.config import load_config  # noqa: E402
from rescue_vslam.modes import annotate, run_image  # noqa: E402
from rescue_vslam.pipeline import Pipeline  # noqa: E402


def main():
    video = os.environ.get("RESCUE_VSLAM_VIDEO") or os.path.join(ROOT, ".cache", "data", "vtest.avi")
    capture = cv2.VideoCapture(video)
    capture.set(cv2.CAP_PROP_POS_FRAMES, 100)
    ok, frame = capture.read()
    if not ok:
        print("error: cannot read frame 100 of %s" % video, file=sys.stderr)
        return 2
    h, w = frame.shape[:2]
    mask = np.zeros((h, w), np.uint8)
    mask[380:400, 120:560] = 255          # a fallen shelf across the floor
    mask[120:330, 660:700] = 255          # a pillar
    figures = os.path.join(HERE, "figures")
    os.makedirs(figures, exist_ok=True)
    with tempfile.TemporaryDirectory() as tmp:
        image = os.path.join(tmp, "frame.png")
        mask_path = os.path.join(tmp, "mask.png")
        cv2.imwrite(image, frame)
        cv2.imwrite(mask_path, mask)
        config = load_config()
        result = run_image(image, tmp, config, mask_path)
        for name in ("sector_map", "navigation_map", "cost_heatmap", "cost_surface"):
            picture = cv2.imread(os.path.join(tmp, name + ".png"))
            cv2.imwrite(os.path.join(figures, name + ".jpg"), picture, [cv2.IMWRITE_JPEG_QUALITY, 82])
        pipeline = Pipeline(config, mask=mask)
        side = annotate(frame, pipeline.process(frame), config)
        side = cv2.resize(side, (side.shape[1] * 2 // 3, side.shape[0] * 2 // 3))
        cv2.imwrite(os.path.join(figures, "annotated_frame.jpg"), side, [cv2.IMWRITE_JPEG_QUALITY, 82])
    print("target:", result.sectors[result.target] if result.target is not None else None)
    slam_figure(figures)
    return 0


def slam_figure(figures):
    """Top view of ./rescue slam on the KITTI frames with the aligned ground truth."""
    from rescue_vslam.slam.runner import run_slam
    kitti = os.path.join(ROOT, ".cache", "data", "kitti06_0000_0050")
    if not os.path.isdir(kitti):
        print("no KITTI frames in %s: SLAM figure skipped" % kitti, file=sys.stderr)
        return
    with tempfile.TemporaryDirectory() as tmp:
        s = run_slam(os.path.join(kitti, "image_l"), os.path.join(kitti, "calib.txt"), tmp,
                     gt=os.path.join(kitti, "poses.txt"))
        picture = cv2.imread(os.path.join(tmp, "trajectory.png"))
        cv2.imwrite(os.path.join(figures, "slam_kitti06.jpg"), picture,
                    [cv2.IMWRITE_JPEG_QUALITY, 85])
    print("SLAM figure: ATE %.3f m, %.1f fps" % (s["ate"], s["fps"]))


if __name__ == "__main__":
    sys.exit(main())
