"""REP-105's map -> odom (rescue_vslam_ros.frames, numpy only): composing the published
map -> odom with the odometry's odom -> camera gives SLAM's map -> camera, for any poses."""

import math

import numpy as np
from hypothesis import given, settings, strategies as st

from rescue_vslam_ros import frames

finite = st.floats(-50, 50, allow_nan=False, allow_infinity=False)
angle = st.floats(-math.pi, math.pi, allow_nan=False)


def rot_z(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])


def rot_x(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[1.0, 0, 0], [0, c, -s], [0, s, c]])


@st.composite
def rigid(draw):
    T = np.eye(4)
    T[:3, :3] = rot_z(draw(angle)) @ rot_x(draw(angle)) @ rot_z(draw(angle))
    T[:3, 3] = [draw(finite), draw(finite), draw(finite)]
    return T


@settings(max_examples=200, deadline=None)
@given(rigid(), rigid(), rigid())
def test_map_odom_then_odom_camera_is_map_camera(T_map_cam, T_odom_base, T_base_cam):
    T_odom_cam = T_odom_base @ T_base_cam
    T_map_odom = frames.map_to_odom(T_map_cam, T_odom_cam)
    np.testing.assert_allclose(T_map_odom @ T_odom_base @ T_base_cam, T_map_cam, atol=1e-8)
    # a rigid transform: rotation orthonormal, last row untouched
    np.testing.assert_allclose(T_map_odom[:3, :3] @ T_map_odom[:3, :3].T, np.eye(3), atol=1e-9)
    np.testing.assert_allclose(T_map_odom[3], [0, 0, 0, 1])


@settings(max_examples=100, deadline=None)
@given(rigid())
def test_inverse(T):
    np.testing.assert_allclose(frames.inverse(T) @ T, np.eye(4), atol=1e-9)
    np.testing.assert_allclose(T @ frames.inverse(T), np.eye(4), atol=1e-9)


def test_known_values():
    # odometry and SLAM agree: map -> odom is the identity
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = rot_z(0.3), [1.0, 2.0, 0.0]
    np.testing.assert_allclose(frames.map_to_odom(T, T), np.eye(4), atol=1e-12)
    # SLAM says the camera is at x=1, odometry says y=2: odom sits at (1, -2) in map
    T_map_cam, T_odom_cam = np.eye(4), np.eye(4)
    T_map_cam[0, 3], T_odom_cam[1, 3] = 1.0, 2.0
    np.testing.assert_allclose(frames.map_to_odom(T_map_cam, T_odom_cam)[:3, 3], [1, -2, 0])
    # odometry turned 90 degrees left that SLAM did not see: odom is turned 90 degrees right
    T_odom_cam = np.eye(4)
    T_odom_cam[:3, :3] = rot_z(math.pi / 2)
    np.testing.assert_allclose(frames.map_to_odom(np.eye(4), T_odom_cam)[:3, :3],
                               rot_z(-math.pi / 2), atol=1e-12)
