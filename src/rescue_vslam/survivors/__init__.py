"""Survivors on the map, in metres (docs/interfaces.md §6), ROS-free: the ground plane from the SLAM map
points and the metric scale it gives (:mod:`.ground`), the map seen in metres (:mod:`.metric`), a person's foot point in the world
(:mod:`.placement`), sightings associated into survivors across frames and loop closures
(:mod:`.tracker`), ``survivors.csv`` (:mod:`.csvfile`), and the floor's depth from how it
moves between two pictures (:mod:`.floor_views`, for maps without floor points). numpy and
scipy; OpenCV to undistort pixels when distortion coefficients are given and to warp the
floor views."""

from rescue_vslam.survivors.csvfile import (SURVIVORS_HEADER, read_survivors_csv,
                                            survivors_csv_text, write_survivors_csv)
from rescue_vslam.survivors.ground import (GroundPlane, ScaleKeeper, camera_height,
                                           down_axis, fit_ground_plane, metric_scale)
from rescue_vslam.survivors.metric import MetricView, scaled_pose
from rescue_vslam.survivors.placement import (GROUND, MAP_POINTS, Placement, feet_visible,
                                              ground_point, map_points_depth, place_person)
from rescue_vslam.survivors.tracker import Sighting, Survivor, SurvivorTracker

__all__ = ["GroundPlane", "ScaleKeeper", "camera_height", "down_axis", "fit_ground_plane",
           "metric_scale", "MetricView", "scaled_pose", "Placement", "GROUND", "MAP_POINTS", "feet_visible", "ground_point",
           "map_points_depth", "place_person", "Sighting", "Survivor", "SurvivorTracker",
           "SURVIVORS_HEADER", "survivors_csv_text", "write_survivors_csv",
           "read_survivors_csv"]
