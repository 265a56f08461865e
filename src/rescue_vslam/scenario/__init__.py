"""The rescue scenario (DESIGN §6): a seeded, generated sequence of a monocular camera at a
known height walking through textured rooms and a corridor, where real people (cut out of
the shared pedestrian video) stand and walk, with exact ground truth for the camera and
every person. ROS-free: numpy and OpenCV.

    info = generate("out/scenario", seed=3)        # images/, calib.txt, poses.txt, ...
    sc = load("out/scenario")                      # frames, K, poses (4x4), people, info

``python -m rescue_vslam.scenario --seed N --out DIR`` does the same from the shell."""

from rescue_vslam.scenario.generator import (PEOPLE_HEADER, Built, PersonRow, Scenario,
                                             ScenarioInfo, build_scene, generate, load)
from rescue_vslam.scenario.render import CEILING, FLOOR, PERSON, WALL, Buffers

__all__ = ["generate", "load", "build_scene", "Scenario", "ScenarioInfo", "PersonRow", "Built",
           "Buffers", "FLOOR", "CEILING", "WALL", "PERSON", "PEOPLE_HEADER"]
