"""The generated evaluation set (issue 23): seeded KITTI-like roads and indoor runs, rendered
into ``.cache/evalset/<name>/`` in the KITTI clip's layout (``image_l/``, ``calib.txt``,
``poses.txt``) so the ``./rescue slam`` code path and ORB-SLAM3 run on the same frames."""
