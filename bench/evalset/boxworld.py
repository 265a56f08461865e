"""A z-buffered ray caster for worlds of textured rectangles (the faces of boxes) over an
infinite textured ground plane, under a sky at infinity: what the road sequences are made of.

World frame: x right, y down, z forward (the camera's frame at yaw 0), ground at y = 0, so a
camera ``h`` metres above it has y = -h. Each face is only ray cast inside the bounding box
of its projection (clipped to the near plane), so a frame costs about its pixels times the
overdraw. Textures are grey float32 mip pyramids; each pixel samples the level its texel
footprint asks for (isotropic, from depth and incidence), so far facades do not alias."""

import math
from typing import List, NamedTuple, Optional, Tuple

import cv2
import numpy as np

from rescue_vslam.scenario.people import Camera as _ScenarioCamera

LEVELS = 4
NEAR = 0.1


class Camera(_ScenarioCamera):
    """The rescue scenario's pinhole camera (fx, fy, cx, cy, width, height), with its K."""

    __slots__ = ()

    @property
    def K(self) -> np.ndarray:
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])


class Face(NamedTuple):
    """A rectangle ``origin + a u + b v`` (0 <= a, b <= 1) showing ``levels[0]`` with its
    column 0 along a = 0 and row 0 along b = 0; seen from the side ``u x v`` points to."""
    origin: np.ndarray
    u: np.ndarray
    v: np.ndarray
    levels: List[np.ndarray]
    ppm: float                  # texels per metre of level 0


def pyramid(tex: np.ndarray) -> List[np.ndarray]:
    out = [np.ascontiguousarray(tex, dtype=np.float32)]
    for _ in range(1, LEVELS):
        prev = out[-1]
        if min(prev.shape[:2]) < 4:
            out.append(prev)
        else:
            out.append(cv2.pyrDown(prev))
    return out


def face(origin, u, v, tex: np.ndarray, ppm: float) -> Face:
    return Face(np.asarray(origin, float), np.asarray(u, float), np.asarray(v, float),
                pyramid(tex), float(ppm))


def box_faces(centre, yaw: float, length: float, width: float, height: float,
              textures, ppm: float, base: float = 0.0) -> List[Face]:
    """The four sides and the top of a box whose bottom is ``base`` metres above the ground
    (y = 0), ``length`` along
    heading ``yaw`` (forward = (sin yaw, cos yaw) in (x, z)), centred on ``centre`` (x, z).
    ``textures``: callable (metres wide, metres high, side index) -> grey texture."""
    f = np.array([math.sin(yaw), 0.0, math.cos(yaw)])
    r = np.array([math.cos(yaw), 0.0, -math.sin(yaw)])
    down = np.array([0.0, 1.0, 0.0])
    c = np.array([centre[0], -float(base), centre[1]])
    top = -height * down
    hl, hw = length / 2.0, width / 2.0
    # corners on the ground, counter-clockwise seen from above, faces outwards
    p = [c - f * hl - r * hw, c + f * hl - r * hw, c + f * hl + r * hw, c - f * hl + r * hw]
    out = []
    for i in range(4):
        a, b = p[i], p[(i + 1) % 4]
        w = float(np.linalg.norm(b - a))
        # from the top of corner a along the edge to b, then down: u x v points outwards
        out.append(face(a + top, b - a, -top, textures(w, height, i), ppm))
    roof = textures(length, width, 4)
    out.append(face(p[3] + top, p[2] - p[3], p[0] - p[3], roof, ppm))   # faces up
    return [fc for fc in out if fc is not None]


class World(NamedTuple):
    faces: List[Face]
    ground: List[np.ndarray]    # tiling grey pyramid
    ground_ppm: float
    sky: np.ndarray             # (H, W) grey panorama: columns = azimuth, rows = elevation
    shade: np.ndarray           # (n_faces,) light factor of each face


def _clip_near(pts: np.ndarray) -> np.ndarray:
    """Sutherland-Hodgman of a convex polygon (camera frame, (n, 3)) against z >= NEAR."""
    out = []
    n = len(pts)
    for i in range(n):
        a, b = pts[i], pts[(i + 1) % n]
        ina, inb = a[2] >= NEAR, b[2] >= NEAR
        if ina:
            out.append(a)
        if ina != inb:
            t = (NEAR - a[2]) / (b[2] - a[2])
            out.append(a + t * (b - a))
    return np.array(out).reshape(-1, 3)


def _remap_flat(src: np.ndarray, mx: np.ndarray, my: np.ndarray, border: int) -> np.ndarray:
    """cv2.remap of scattered coordinates (1-D), folded into rows (remap wants < 32767 a side)."""
    n = len(mx)
    width = 4096
    rows = -(-n // width)
    pad = rows * width - n
    fx = np.concatenate([mx, np.zeros(pad, np.float32)]).reshape(rows, width)
    fy = np.concatenate([my, np.zeros(pad, np.float32)]).reshape(rows, width)
    return cv2.remap(src, fx, fy, cv2.INTER_LINEAR, borderMode=border).ravel()[:n]


def _sample(levels: List[np.ndarray], sx: np.ndarray, sy: np.ndarray, level: np.ndarray,
            wrap: bool) -> np.ndarray:
    """Per pixel, level ``level`` of the pyramid at level-0 texel coordinates (sx, sy)."""
    out = np.zeros(sx.shape, np.float32)
    border = cv2.BORDER_WRAP if wrap else cv2.BORDER_REPLICATE
    for lv in np.unique(level):
        sel = level == lv
        k = 1.0 / (1 << int(lv))
        mx = (sx[sel] * k - 0.5).astype(np.float32)
        my = (sy[sel] * k - 0.5).astype(np.float32)
        out[sel] = _remap_flat(levels[int(lv)], mx, my, border)
    return out


def _levels_for(footprint: np.ndarray) -> np.ndarray:
    return np.clip(np.floor(np.log2(np.maximum(footprint, 1e-6)) + 0.35), 0, LEVELS - 1).astype(np.int8)


def _corner_array(world: World) -> np.ndarray:
    key = id(world.faces)
    if _CORNERS.get("key") != key:
        o = np.array([fc.origin for fc in world.faces]).reshape(-1, 3)
        u = np.array([fc.u for fc in world.faces]).reshape(-1, 3)
        v = np.array([fc.v for fc in world.faces]).reshape(-1, 3)
        _CORNERS["key"] = key
        _CORNERS["corners"] = np.stack([o, o + u, o + u + v, o + v], axis=1)
        _CORNERS["normals"] = np.cross(u, v)
        _CORNERS["faces"] = world.faces    # keeps the id valid
    return _CORNERS["corners"], _CORNERS["normals"]


_CORNERS = {}


def _candidates(world: World, cam: Camera, R: np.ndarray, C: np.ndarray) -> np.ndarray:
    """Indices of the faces that may show: facing the camera, not wholly behind it, not
    wholly off one side of the image."""
    if not world.faces:
        return np.zeros(0, int)
    corners, normals = _corner_array(world)
    front = np.einsum("ij,ij->i", C[None, :] - corners[:, 0], normals) > 0
    pc = (corners - C) @ R            # (F, 4, 3) camera frame (R is camera-to-world)
    z = pc[..., 2]
    ahead = (z >= NEAR).any(axis=1)
    zs = np.maximum(z, NEAR)
    x = pc[..., 0] / zs
    y = pc[..., 1] / zs
    behind = z < NEAR                 # a corner behind spans everything sideways: keep it
    xl, xr = (0 - cam.cx) / cam.fx, (cam.width - cam.cx) / cam.fx
    yt, yb = (0 - cam.cy) / cam.fy, (cam.height - cam.cy) / cam.fy
    off = (((x < xl) & ~behind).all(axis=1) | ((x > xr) & ~behind).all(axis=1) |
           ((y < yt) & ~behind).all(axis=1) | ((y > yb) & ~behind).all(axis=1))
    return np.flatnonzero(front & ahead & ~off)


def render(world: World, cam: Camera, T_wc: np.ndarray, depth_out: bool = False):
    """Grey float32 image (0-255, before camera effects) seen from camera-to-world ``T_wc``;
    with ``depth_out`` also the per-pixel depth (camera z, inf for sky) and the face index
    (-1 ground, -2 sky)."""
    W, H = cam.width, cam.height
    R = T_wc[:3, :3]
    C = T_wc[:3, 3]
    Rcw = R.T
    xn = (np.arange(W) - cam.cx) / cam.fx
    yn = (np.arange(H) - cam.cy) / cam.fy
    img = np.zeros((H, W), np.float32)
    zbuf = np.full((H, W), np.inf, np.float32)
    owner = np.full((H, W), -2, np.int32)
    f_pix = 0.5 * (cam.fx + cam.fy)
    xn32, yn32 = xn.astype(np.float32), yn.astype(np.float32)
    todo = []
    for i in _candidates(world, cam, R, C):
        fc = world.faces[i]
        corners = np.array([fc.origin, fc.origin + fc.u, fc.origin + fc.u + fc.v, fc.origin + fc.v])
        poly = _clip_near((corners - C) @ Rcw.T)
        if len(poly) < 3:
            continue
        u = cam.fx * poly[:, 0] / poly[:, 2] + cam.cx
        v = cam.fy * poly[:, 1] / poly[:, 2] + cam.cy
        u0, u1 = max(0, int(math.floor(u.min()))), min(W, int(math.ceil(u.max())) + 1)
        v0, v1 = max(0, int(math.floor(v.min()))), min(H, int(math.ceil(v.max())) + 1)
        if u1 > u0 and v1 > v0:
            todo.append((float(poly[:, 2].min()), int(i), u0, u1, v0, v1))
    todo.sort()     # front to back: a face wholly behind what is drawn is skipped
    for zmin, i, u0, u1, v0, v1 in todo:
        zb = zbuf[v0:v1, u0:u1]
        if zb.max() < zmin:
            continue
        fc = world.faces[i]
        n = np.cross(fc.u, fc.v)
        dx = xn32[None, u0:u1]
        dy = yn32[v0:v1, None]
        nc = Rcw @ n                       # the normal in the camera frame
        oc = Rcw @ (fc.origin - C)
        denom = np.float32(nc[0]) * dx + np.float32(nc[1]) * dy + np.float32(nc[2])
        with np.errstate(divide="ignore", invalid="ignore"):
            t = np.float32(np.dot(oc, nc)) / denom     # camera depth of the hit (ray z = 1)
        ok = (t > NEAR) & (t < zb)
        if not ok.any():
            continue
        uc, vc = Rcw @ fc.u, Rcw @ fc.v
        uu, vv = float(np.dot(uc, uc)), float(np.dot(vc, vc))
        ga = (np.float32(uc[0] / uu) * dx + np.float32(uc[1] / uu) * dy + np.float32(uc[2] / uu))
        gb = (np.float32(vc[0] / vv) * dx + np.float32(vc[1] / vv) * dy + np.float32(vc[2] / vv))
        a = t * ga - np.float32(np.dot(oc, uc) / uu)
        b = t * gb - np.float32(np.dot(oc, vc) / vv)
        ok &= (a >= 0) & (a <= 1) & (b >= 0) & (b <= 1)
        if not ok.any():
            continue
        tt = t[ok]
        ray_len = np.sqrt(dx ** 2 + dy ** 2 + 1.0)
        cos_in = (np.abs(denom) / (ray_len * np.float32(np.linalg.norm(nc))))[ok]
        fp = fc.ppm * tt / f_pix / np.sqrt(np.maximum(cos_in, 0.05))
        h0, w0 = fc.levels[0].shape[:2]
        vals = _sample(fc.levels, a[ok] * w0, b[ok] * h0, _levels_for(fp), False)
        sub = img[v0:v1, u0:u1]
        sub[ok] = vals * world.shade[i]
        zb[ok] = tt
        owner[v0:v1, u0:u1][ok] = i
    # ground (y = 0) where nothing nearer was drawn, and the sky above the horizon; only the
    # pixels no face covers
    rows, cols = np.nonzero(~np.isfinite(zbuf))
    if len(rows):
        xr, yr = xn32[cols], yn32[rows]
        R32 = R.astype(np.float32)
        dxw = R32[0, 0] * xr + R32[0, 1] * yr + R32[0, 2]
        dyw = R32[1, 0] * xr + R32[1, 1] * yr + R32[1, 2]
        dzw = R32[2, 0] * xr + R32[2, 1] * yr + R32[2, 2]
        g = dyw > 1e-6
        if g.any():
            tgs = np.float32(-C[1]) / dyw[g]    # camera depth of the ground hit (ray z = 1)
            gx = (np.float32(C[0]) + tgs * dxw[g]) * np.float32(world.ground_ppm)
            gz = (np.float32(C[2]) + tgs * dzw[g]) * np.float32(world.ground_ppm)
            ray_len = np.sqrt(xr[g] ** 2 + yr[g] ** 2 + 1.0)
            cos_in = dyw[g] / ray_len
            fp = world.ground_ppm * tgs / f_pix / np.sqrt(np.maximum(cos_in, 0.02))
            gr, gc = rows[g], cols[g]
            img[gr, gc] = _sample(world.ground, gx, gz, _levels_for(fp), True)
            zbuf[gr, gc] = tgs
            owner[gr, gc] = -1
        sk = ~g
        if sk.any():
            sh, sw = world.sky.shape
            norm = np.sqrt(dxw[sk] ** 2 + dyw[sk] ** 2 + dzw[sk] ** 2)
            az = np.arctan2(dxw[sk], dzw[sk])
            el = np.arcsin(np.clip(-dyw[sk] / norm, -1, 1))
            sx = ((az / (2 * math.pi)) % 1.0) * sw
            sy = np.clip(1.0 - el / (math.pi / 2), 0, 1) * (sh - 1)
            img[rows[sk], cols[sk]] = _remap_flat(world.sky, sx.astype(np.float32),
                                                  sy.astype(np.float32), cv2.BORDER_WRAP)
    if depth_out:
        return img, zbuf, owner
    return img


def project(cam: Camera, T_wc: np.ndarray, pts: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
    """Pixel coordinates (n, 2) and camera depths (n,) of world points (n, 3)."""
    pc = (np.asarray(pts, float) - T_wc[:3, 3]) @ T_wc[:3, :3]
    return np.stack([cam.fx * pc[:, 0] / pc[:, 2] + cam.cx,
                     cam.fy * pc[:, 1] / pc[:, 2] + cam.cy], axis=1), pc[:, 2]


def camera_effects(img: np.ndarray, rng: np.random.Generator, gain: float, gamma: float,
                   noise_sigma: float, blur: float, vignette: Optional[np.ndarray] = None
                   ) -> np.ndarray:
    """Exposure gain, gamma, lens blur, vignetting and sensor noise; uint8 out."""
    out = np.clip(img * gain, 0, 255) / 255.0
    out = 255.0 * out ** gamma
    if blur > 0:
        out = cv2.GaussianBlur(out, (0, 0), blur)
    if vignette is not None:
        out = out * vignette
    out = out + rng.normal(0.0, noise_sigma, out.shape).astype(np.float32)
    return np.clip(np.rint(out), 0, 255).astype(np.uint8)


_VIGNETTES = {}


def vignetting(cam: Camera, strength: float) -> np.ndarray:
    key = (cam, round(strength, 6))
    if key not in _VIGNETTES:
        _VIGNETTES.clear()
        _VIGNETTES[key] = _vignetting(cam, strength)
    return _VIGNETTES[key]


def _vignetting(cam: Camera, strength: float) -> np.ndarray:
    uu, vv = np.meshgrid(np.arange(cam.width) - cam.cx, np.arange(cam.height) - cam.cy)
    r2 = (uu ** 2 + vv ** 2) / float(cam.cx ** 2 + cam.cy ** 2)
    return (1.0 - strength * r2).astype(np.float32)
