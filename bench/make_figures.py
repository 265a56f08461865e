#!/usr/bin/env python3
"""Regenerates the README's pictures in bench/figures/ from a real vtest.avi frame (frame 100)
with a hand-drawn obstacle mask, and the SLAM top view on the KITTI frames and the
position error on its held-out variants (bench/kitti_variants.py):
./rescue env python -m bench.make_figures"""

import contextlib
import os
import sys
import tempfile

import cv2
import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)

from rescue_vslam.params.loader import load_config
from rescue_vslam.app.modes import annotate, run_image
from rescue_vslam.app.pipeline import Pipeline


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
        plan = run_image(image, tmp, config, mask_path)
        for name in ("sector_map", "navigation_map", "cost_heatmap", "cost_surface"):
            picture = cv2.imread(os.path.join(tmp, name + ".png"))
            cv2.imwrite(os.path.join(figures, name + ".jpg"), picture, [cv2.IMWRITE_JPEG_QUALITY, 82])
        pipeline = Pipeline(config, mask=mask)
        side = annotate(frame, pipeline.process(frame), config)
        side = cv2.resize(side, (side.shape[1] * 2 // 3, side.shape[0] * 2 // 3))
        cv2.imwrite(os.path.join(figures, "annotated_frame.jpg"), side, [cv2.IMWRITE_JPEG_QUALITY, 82])
    print("target:", plan.target.sector if plan.target is not None else None)
    slam_figure(figures)
    variants_figure(figures)
    return 0


def slam_figure(figures):
    """Top view of ./rescue slam on the KITTI frames with the aligned ground truth."""
    from rescue_vslam.app.slam_mode import run_slam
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


def variants_figure(figures):
    """Position error per frame of SLAM on the clip and its held-out variants, over the
    original KITTI frame number (so the same stretch of road lines up across variants)."""
    from matplotlib.figure import Figure
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from bench.kitti_variants import VARIANTS, frame_order, parts_of, variant_in_temp_folder
    from rescue_vslam.viz.cost_plots import colormap
    from rescue_vslam.slam.evaluation import ate, read_kitti_poses
    from rescue_vslam.app.slam_mode import run_slam
    kitti = os.path.join(ROOT, ".cache", "data", "kitti06_0000_0050")
    if not os.path.isdir(kitti):
        print("no KITTI frames in %s: variants figure skipped" % kitti, file=sys.stderr)
        return
    fig = Figure(figsize=(11, 4.8), dpi=100)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, 1, 1)
    cmap = colormap("tab10")
    original = {"images": os.path.join(kitti, "image_l"), "calib": os.path.join(kitti, "calib.txt"),
                "poses": os.path.join(kitti, "poses.txt")}
    n_frames = len(read_kitti_poses(original["poses"]))
    for k, name in enumerate(("original",) + tuple(VARIANTS)):
        with (contextlib.nullcontext(original) if name == "original"
              else variant_in_temp_folder(kitti, name)) as paths:
            order = frame_order(n_frames, parts_of(name) if name != "original" else [])
            s = run_slam(paths["images"], paths["calib"], out_dir=None, gt=paths["poses"],
                         keep_system=True)
            gt = read_kitti_poses(paths["poses"])
            traj = s["system"].trajectory()
        idx = np.array([i for i, _, _ in traj])
        est = np.array([T[:3, 3] for _, _, T in traj])
        r = ate(est, gt[idx, :3, 3])
        err = np.linalg.norm(r.align(est) - gt[idx, :3, 3], axis=1)
        frames = np.array(order)[idx]
        sort = np.argsort(frames)
        style = dict(color="k", lw=2.2) if name == "original" else dict(color=cmap(k % 10), lw=1)
        ax.plot(frames[sort], err[sort], ".-", ms=3, label="%s (%.3f m)" % (name, r.rmse), **style)
    ax.axhline(0.10, color="r", ls="--", lw=1)
    ax.text(0.5, 0.103, "0.10 m target (ATE RMSE)", color="r", fontsize=8)
    ax.set_xlabel("KITTI 06 frame (the same place in every variant)")
    ax.set_ylabel("position error after Sim(3) alignment [m]")
    ax.set_title("SLAM on the clip and on ten held-out variants of it (legend: ATE RMSE)")
    ax.set_ylim(0, None)
    ax.grid(True, alpha=0.3)
    ax.legend(loc="upper left", fontsize=7, ncol=2)
    fig.tight_layout()
    path = os.path.join(figures, "slam_variants.png")
    fig.savefig(path)
    picture = cv2.imread(path)
    os.remove(path)
    cv2.imwrite(os.path.join(figures, "slam_variants.jpg"), picture, [cv2.IMWRITE_JPEG_QUALITY, 85])
    print("SLAM variants figure written")


if __name__ == "__main__":
    sys.exit(main())
