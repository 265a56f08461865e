"""The floor's depth from its motion between two views (survivors/floor_views.py), on floors
rendered here: a textured plane a known height under a level pinhole camera."""

import cv2
import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from rescue_vslam.survivors.floor_views import (MAX_GAP_FRAMES, MIN_PAIRS, pair_depth,
                                                thumbnail, thumbnail_K, views_floor_depth)

W, H = 320, 240
K = np.array([[250.0, 0, 159.5], [0, 250.0, 119.5], [0, 0, 1]])
TEXTURE_M = 0.01                      # metres per texture pixel


def _texture(seed: int, flat: bool = False) -> np.ndarray:
    rng = np.random.default_rng(seed)
    if flat:
        return np.full((1600, 1600), 120, np.float32)
    noise = rng.normal(0, 1, (1600, 1600)).astype(np.float32)
    tex = cv2.GaussianBlur(noise, (0, 0), 2.0) + 0.5 * cv2.GaussianBlur(noise, (0, 0), 6.0)
    return cv2.normalize(tex, None, 30, 220, cv2.NORM_MINMAX)


def _render(tex: np.ndarray, height: float, T_cw: np.ndarray, wall_z: float = 50.0) -> np.ndarray:
    """A level camera's view (world: x right, y down, z forward; floor y = height) of the
    floor texture, a grey far wall above the horizon."""
    T_wc = np.linalg.inv(T_cw)
    vv, uu = np.mgrid[0:H, 0:W].astype(np.float64)
    rays = np.stack([uu.ravel(), vv.ravel(), np.ones(uu.size)])
    rays = T_wc[:3, :3] @ (np.linalg.inv(K) @ rays)
    c = T_wc[:3, 3]
    with np.errstate(divide="ignore", invalid="ignore"):
        lam = (height - c[1]) / rays[1]
    x = c[0] + lam * rays[0]
    z = c[2] + lam * rays[2]
    floor = (rays[1] > 1e-6) & (lam > 0) & (z < wall_z)
    mx = np.where(floor, x / TEXTURE_M + tex.shape[1] / 2, -1).astype(np.float32)
    my = np.where(floor, z / TEXTURE_M, -1).astype(np.float32)
    img = cv2.remap(tex, mx.reshape(H, W), my.reshape(H, W), cv2.INTER_LINEAR,
                    borderMode=cv2.BORDER_CONSTANT, borderValue=90)
    return np.clip(img, 0, 255).astype(np.uint8)


def _pose(x=0.0, z=0.0, yaw_deg=0.0, scale=1.0) -> np.ndarray:
    """World-to-camera pose of a level camera at (x, 0, z), turned by yaw about the down
    axis; translation in map units of ``scale`` metres."""
    a = np.radians(yaw_deg)
    R_wc = np.array([[np.cos(a), 0, np.sin(a)], [0, 1, 0], [-np.sin(a), 0, np.cos(a)]])
    T_wc = np.eye(4)
    T_wc[:3, :3] = R_wc
    T_wc[:3, 3] = [x, 0, z]
    return np.linalg.inv(T_wc)


def _in_units(T_cw: np.ndarray, scale: float) -> np.ndarray:
    out = T_cw.copy()
    out[:3, 3] /= scale
    return out


@settings(max_examples=12, deadline=None)
@given(height=st.floats(0.4, 1.6), step=st.floats(0.05, 0.25), yaw=st.floats(-4.0, 4.0),
       sideways=st.floats(-0.05, 0.05), scale=st.floats(0.05, 20.0), seed=st.integers(0, 50))
def test_the_floors_depth_in_map_units(height, step, yaw, sideways, scale, seed):
    """A floor ``height`` m under the camera, the camera walking ``step`` m and turning a
    little, the poses in units of ``scale`` m: the depth comes back in those units."""
    tex = _texture(seed)
    T1, T2 = _pose(), _pose(x=sideways, z=step, yaw_deg=yaw)
    img1, img2 = _render(tex, height, T1), _render(tex, height, T2)
    d = pair_depth(img1, img2, _in_units(T1, scale), _in_units(T2, scale), K)
    assert d is not None
    assert d * scale == pytest.approx(height, rel=0.05)


def test_a_turn_on_the_spot_or_a_bare_floor_says_nothing():
    tex = _texture(1)
    T1, T2 = _pose(), _pose(yaw_deg=5.0)
    assert pair_depth(_render(tex, 0.8, T1), _render(tex, 0.8, T2), T1, T2, K) is None
    bare = _texture(1, flat=True)
    T3 = _pose(z=0.15)
    assert pair_depth(_render(bare, 0.8, T1), _render(bare, 0.8, T3), T1, T3, K) is None


def test_a_map_needs_several_pairs_near_each_other_in_time():
    tex = _texture(2)
    views = []
    for k in range(5):
        T = _pose(z=0.1 * k)
        views.append((3 * k, _render(tex, 0.7, T), T))
    cache = {}
    d = views_floor_depth(views, K, cache, keys=list(range(5)))
    assert d == pytest.approx(0.7, rel=0.05)
    assert len(cache) == 4
    # the same answer from the cache alone
    assert views_floor_depth([(i, None if k else g, T) for k, (i, g, T) in enumerate(views)],
                             K, cache, keys=list(range(5))) is None   # a picture missing: no pair
    assert views_floor_depth(views, K, cache, keys=list(range(5))) == d
    assert views_floor_depth(views[:MIN_PAIRS], K) is None              # too few pairs
    far = [(i * (MAX_GAP_FRAMES + 1), g, T) for i, g, T in views]
    assert views_floor_depth(far, K) is None                            # too far apart


def test_the_thumbnails_camera_matrix():
    rng = np.random.default_rng(0)
    Kf = np.array([[500.0, 0, 319.5], [0, 500.0, 239.5], [0, 0, 1]])
    Kh = thumbnail_K(Kf, (640, 480))
    image = np.zeros((480, 640, 3), np.uint8)
    for _ in range(20):
        X = np.array([rng.uniform(-1, 1), rng.uniform(-0.7, 0.7), rng.uniform(2, 5)])
        u, v, _ = Kf @ X / X[2]
        uh, vh, _ = Kh @ X / X[2]
        # pixel centres: x_half = (x + 0.5) / 2 - 0.5
        assert uh == pytest.approx((u + 0.5) / 2 - 0.5) and vh == pytest.approx((v + 0.5) / 2 - 0.5)
    assert thumbnail(image).shape == (240, 320)
