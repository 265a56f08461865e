"""Run ORB-SLAM3 (monocular) on a KITTI-style folder and write what it did as JSON. Executed by
the ORB-SLAM3 venv's python (``.cache/orbvenv``, see bench/evalset/orbslam3.py), never
imported by the project:

    orbvenv/bin/python orbslam3_runner.py FOLDER VOCAB SETTINGS_YAML FPS MAX_FRAMES OUT_JSON

The frames are read before the run, so the fps is ORB-SLAM3's tracking alone (its local
mapping and loop closing run in their own threads). Poses are the biggest map's, as
``save_trajectory_euroc`` writes them at the end (one frame of reference, after its BA)."""

import json
import os
import sys
import time


def _write(path, data):
    tmp = path + ".tmp"
    with open(tmp, "w") as handle:
        json.dump(data, handle)
    os.replace(tmp, path)


def main(argv):
    folder, vocab, settings, fps, max_frames, out = argv
    import cv2
    import pyorbslam3 as pos
    fps, max_frames = float(fps), int(max_frames)
    names = sorted(f for f in os.listdir(os.path.join(folder, "image_l")) if f.endswith(".png"))
    if max_frames > 0:
        names = names[:max_frames]
    images = [cv2.imread(os.path.join(folder, "image_l", n), cv2.IMREAD_GRAYSCALE) for n in names]
    t0 = time.perf_counter()
    slam = pos.Slam(vocab, settings, pos.Sensor.MONOCULAR, use_viewer=False)
    setup_s = time.perf_counter() - t0
    states, valid = [], 0
    t_track = 0.0
    for k, img in enumerate(images):
        t = time.perf_counter()
        r = slam.track_monocular(img, k / fps)
        t_track += time.perf_counter() - t
        states.append(str(r.state))
        valid += bool(r.pose_valid)
    result = {"frames": len(images), "track_s": t_track, "setup_s": setup_s,
              "pose_valid_frames": valid, "poses": {}, "states": states, "saved": False}
    _write(out, result)          # kept if ORB-SLAM3 dies saving (it does on an empty map)
    traj = out + ".euroc.txt"
    slam.save_trajectory_euroc(traj)
    if os.path.isfile(traj):
        for line in open(traj):
            v = line.split()
            if len(v) < 8 or line.startswith("#"):
                continue
            k = int(round(float(v[0]) * 1e-9 * fps))
            result["poses"][k] = [float(x) for x in v[1:8]]    # tx ty tz qx qy qz qw
    result["saved"] = True
    _write(out, result)
    slam.shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
