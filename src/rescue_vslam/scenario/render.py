"""The renderer: a column ray caster on the 2-D floor plan. The camera has yaw only (no roll,
no pitch), so each image column's ray hits one wall at one depth; a pixel of that column is
wall between the ceiling and floor rows of that depth, floor below (depth from the row
alone) and ceiling above. Every texture (walls, floor, ceiling, with their mip levels) lives
in one atlas, so a frame is one ``cv2.remap``. People are billboards parallel to the image
plane, scaled to their metric height, feet on the floor, cut per column by the wall depth
and drawn far to near; their ground truth (visible box, visible fraction) comes from the
same pixels. Surfaces and depths can be returned per pixel for tests."""

import math
from typing import Dict, List, NamedTuple, Optional, Tuple

import cv2
import numpy as np

from rescue_vslam.scenario import textures as tx
from rescue_vslam.scenario.people import Camera, Person
from rescue_vslam.scenario.plan import RES, Plan
from rescue_vslam.scenario.sprites import Track

WALL_PPM = 150.0      # texels per metre on walls
FLOOR_RATIO = 2       # floor texels per plan raster cell (2 cm): 1 cm texels
CEIL_RATIO = 1
PAD = 8               # texels of replicated border around each texture in the atlas
LEVELS = 4            # mip levels 0..3

FLOOR, CEILING, WALL, PERSON = 0, 1, 2, 3


class Buffers(NamedTuple):
    """Per pixel: ``depth`` = camera z of what was drawn (metres), ``surface`` = FLOOR,
    CEILING, WALL or PERSON, ``index`` = the wall's index (walls), the person's id (people),
    else -1."""
    depth: np.ndarray
    surface: np.ndarray
    index: np.ndarray


class PersonView(NamedTuple):
    pid: int
    foot: np.ndarray          # (2,) plan position of the foot point
    box: Optional[Tuple[float, float, float, float]]   # visible box, K's pixel coordinates
    visible: float


class Atlas(NamedTuple):
    image: np.ndarray               # BGR, all levels side by side
    offsets: np.ndarray             # (LEVELS, 2) x, y of each level's origin
    wall_origin: np.ndarray         # (N, 2) level-0 texel (edge) of each wall's (s=0, ceiling)
    floor_origin: np.ndarray        # (2,) level-0 texel (edge) of the floor's plan corner
    ceil_origin: np.ndarray
    plan_corner: np.ndarray         # (2,) plan coordinates of the floor/ceiling textures' corner


def _pack(images: List[np.ndarray], width: int, start_y: int) -> Tuple[List[Tuple[int, int]], int]:
    """Shelf packing: the top-left corner of each image (padded), and the height used."""
    pos = []
    x, y, shelf = 0, start_y, 0
    for img in images:
        h, w = img.shape[:2]
        if x + w > width:
            x, y, shelf = 0, y + shelf, 0
        pos.append((x, y))
        x += w
        shelf = max(shelf, h)
    return pos, y + shelf


def build_atlas(plan: Plan, rng: np.random.Generator) -> Tuple[Atlas, Dict[int, float]]:
    """Textures for every wall, the floor and the ceiling with light baked in, in one atlas.
    Also returns each region's light tint factor for people (mean light)."""
    n_regions = 2 + len(plan.rooms)
    corridor_paint = tx.WALL_PAINTS[int(rng.integers(0, len(tx.WALL_PAINTS)))]
    corridor_style = str(rng.choice(["paint", "panel", "paint", "paper", "tile"]))
    room_paint, room_style, floor_style, tint = {}, {}, {}, {}
    floor_choices = ["tiles", "wood", "carpet", "concrete"]
    for region in range(1, n_regions):
        room_paint[region] = corridor_paint if region == 1 else \
            tx.WALL_PAINTS[int(rng.integers(0, len(tx.WALL_PAINTS)))]
        room_style[region] = corridor_style if region == 1 else \
            str(rng.choice(["paint", "paper", "panel", "tile", "paper", "brick"]))
        floor_style[region] = str(rng.choice(floor_choices))
        tint[region] = np.array(tx.TINTS[int(rng.integers(0, len(tx.TINTS)))], np.float32)
    H = plan.ceiling_height
    walls = []
    for i, ((a, b), n, region) in enumerate(zip(plan.walls, plan.wall_normal, plan.wall_region)):
        region = int(region) if int(region) in room_paint else 1
        length = float(np.linalg.norm(b - a))
        style = room_style[region]
        if style != "brick" and rng.random() < 0.06:
            style = "brick"          # an accent wall
        paint = room_paint[region]
        paint = tuple(int(np.clip(c * rng.uniform(0.93, 1.07), 0, 255)) for c in paint)
        tex = tx.wall_texture(length, H, WALL_PPM, rng, style, paint)
        lamps = plan.lamps.get(region, np.zeros((0, 2)))
        light = tx.wall_light(a, b, n, tex.shape[1], tex.shape[0], WALL_PPM, H, lamps)
        tex = np.clip(tex * (light[..., None] * tint[region]), 0, 255).astype(np.uint8)
        walls.append(cv2.copyMakeBorder(tex, PAD, PAD, PAD, PAD, cv2.BORDER_REPLICATE))
    # floor and ceiling over the free space's bounding box (plus a margin)
    rows, cols = np.nonzero(plan.labels > 0)
    r0, r1 = max(0, rows.min() - 10), min(plan.labels.shape[0], rows.max() + 11)
    c0, c1 = max(0, cols.min() - 10), min(plan.labels.shape[1], cols.max() + 11)
    labels = plan.labels[r0:r1, c0:c1]
    corner = plan.origin + np.array([c0, r0]) * RES
    floor = tx.floor_texture(labels, FLOOR_RATIO, rng, RES, floor_style)
    ceil = tx.ceiling_texture(labels, CEIL_RATIO, RES, plan.lamps, corner, rng)
    # light on the floor per raster cell, then up to the texture
    yy, xx = np.mgrid[0:labels.shape[0], 0:labels.shape[1]]
    pts = corner[None, :] + (np.stack([xx.ravel(), yy.ravel()], axis=1) + 0.5) * RES
    flat = labels.ravel()
    fl = np.ones((len(flat), 3), np.float32)
    cl = np.ones((len(flat), 3), np.float32)
    people_light = {}
    for region in range(1, n_regions):
        sel = flat == region
        if not np.any(sel):
            continue
        lamps = plan.lamps.get(region, np.zeros((0, 2)))
        e = tx.floor_light(pts[sel], lamps, H)
        f = tx.light_factor(e)
        fl[sel] = f[:, None] * tint[region][None, :]
        people_light[region] = float(np.mean(f))
        d2 = np.min(np.sum((pts[sel][:, None, :] - lamps[None, :, :]) ** 2, axis=2), axis=1) \
            if len(lamps) else np.full(int(sel.sum()), 100.0)
        cl[sel] = (0.7 + 0.45 * np.exp(-d2 / 2.0))[:, None] * tint[region][None, :]
    fl = fl.reshape(labels.shape + (3,))
    cl = cl.reshape(labels.shape + (3,))
    floor = np.clip(floor * cv2.resize(fl, (floor.shape[1], floor.shape[0])), 0, 255).astype(np.uint8)
    ceil = np.clip(ceil * cv2.resize(cl, (ceil.shape[1], ceil.shape[0])), 0, 255).astype(np.uint8)
    floor = cv2.copyMakeBorder(floor, PAD, PAD, PAD, PAD, cv2.BORDER_REPLICATE)
    ceil = cv2.copyMakeBorder(ceil, PAD, PAD, PAD, PAD, cv2.BORDER_REPLICATE)
    width = max(4096, floor.shape[1] + ceil.shape[1], max(w.shape[1] for w in walls))
    top = max(floor.shape[0], ceil.shape[0])
    pos, used = _pack(walls, width, top)
    step = 1 << (LEVELS - 1)
    W0 = int(math.ceil(width / step) * step)
    H0 = int(math.ceil(used / step) * step)
    a0 = np.zeros((H0, W0, 3), np.uint8)
    a0[:floor.shape[0], :floor.shape[1]] = floor
    a0[:ceil.shape[0], floor.shape[1]:floor.shape[1] + ceil.shape[1]] = ceil
    for (x, y), img in zip(pos, walls):
        a0[y:y + img.shape[0], x:x + img.shape[1]] = img
    big = np.zeros((H0, W0 + W0 // 2, 3), np.uint8)
    big[:, :W0] = a0
    offsets = [(0, 0)]
    level = a0
    y = 0
    for _ in range(1, LEVELS):
        level = cv2.resize(level, (level.shape[1] // 2, level.shape[0] // 2), interpolation=cv2.INTER_AREA)
        big[y:y + level.shape[0], W0:W0 + level.shape[1]] = level
        offsets.append((W0, y))
        y += level.shape[0]
    atlas = Atlas(big, np.array(offsets, np.float64),
                  np.array([(x + PAD, y_ + PAD) for x, y_ in pos], np.float64),
                  np.array([PAD, PAD], np.float64),
                  np.array([floor.shape[1] + PAD, PAD], np.float64), corner)
    return atlas, people_light


def _visible_box(pixels, exact, width: int, height: int) -> Tuple[float, float, float, float]:
    """The visible box: each side where the visible pixels end, or the sprite's exact outline
    where they reach it (within 2 px: the person's own edge, not a wall, another person or
    the image border), clipped to the image. So a whole person's box is exact, and the foot
    point projects to its bottom centre whenever the feet and both sides are in view."""
    out = [e if abs(p - e) <= 2.0 else p for p, e in zip(pixels, exact)]
    lo = (-0.5, -0.5, -0.5, -0.5)
    hi = (width - 0.5, height - 0.5, width - 0.5, height - 0.5)
    return tuple(float(min(max(v, a), b)) for v, a, b in zip(out, lo, hi))


class Scene:
    """Everything needed to draw frame k: plan, atlas, camera, trajectory, people, sprites."""

    def __init__(self, plan: Plan, atlas: Atlas, cam: Camera, height: float, fps: float,
                 positions: np.ndarray, yaws: np.ndarray, people: List[Person],
                 tracks: List[Track], sprite_frames: Dict[int, np.ndarray],
                 flips: Dict[int, np.ndarray], person_light: Dict[int, float],
                 exposure: np.ndarray, noise_seed: int, noise_sigma: float):
        self.plan = plan
        self.atlas = atlas
        self.cam = cam
        self.h = float(height)
        self.fps = float(fps)
        self.positions = positions      # (n, 2) plan
        self.yaws = yaws                # (n,)
        self.people = people
        self.tracks = tracks
        self.sprite_frames = sprite_frames
        self.flips = flips
        self.person_light = person_light
        self.exposure = exposure
        self.noise_sigma = float(noise_sigma)
        W, H = cam.width, cam.height
        self.xn = ((np.arange(W) - cam.cx) / cam.fx).astype(np.float64)
        self.yn = ((np.arange(H) - cam.cy) / cam.fy).astype(np.float64)
        self.top = np.nonzero(self.yn < 0)[0]
        self.bottom = np.nonzero(self.yn >= 0)[0]
        a = plan.walls[:, 0, :]
        e = plan.walls[:, 1, :] - a
        self.wall_a = a
        self.wall_e = e
        self.wall_len = np.linalg.norm(e, axis=1)
        self.scales = 1.0 / (1 << np.arange(LEVELS)).astype(np.float64)
        # vignetting (uint8 scale for cv2.multiply) and a bank of noise fields
        uu, vv = np.meshgrid(np.arange(W) - cam.cx, np.arange(H) - cam.cy)
        r2 = (uu ** 2 + vv ** 2) / float(cam.cx ** 2 + cam.cy ** 2)
        vig = np.clip(255.0 * (1.0 - 0.25 * r2), 0, 255).astype(np.uint8)
        self.vignette = cv2.merge([vig, vig, vig])
        nrng = np.random.default_rng(noise_seed)
        self.noise_seed = noise_seed
        self.noise_bank = [np.clip(128 + nrng.normal(0, self.noise_sigma, (H + 32, W + 32, 3)),
                                   0, 255).astype(np.uint8) for _ in range(4)]
        self.sprite_cache = {}   # (track, index, flip) -> (premultiplied BGRA float32, count)

    @property
    def frames(self) -> int:
        return len(self.positions)

    # --- geometry -------------------------------------------------------------------------
    def axes(self, k: int) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Camera centre (plan), forward and right floor vectors at frame k."""
        y = float(self.yaws[k])
        f = np.array([math.sin(y), math.cos(y)])
        return self.positions[k], f, np.array([f[1], -f[0]])

    def cast(self, C: np.ndarray, f: np.ndarray, r: np.ndarray):
        """Per image column: the depth (camera z) of the nearest wall, its index and where
        along it (metres from its start) the ray hits."""
        d = f[None, :] + self.xn[:, None] * r[None, :]          # (W, 2), forward part 1
        ac = self.wall_a - C[None, :]                           # (N, 2)
        e = self.wall_e
        denom = d[:, None, 0] * e[None, :, 1] - d[:, None, 1] * e[None, :, 0]   # cross(d, e)
        with np.errstate(divide="ignore", invalid="ignore"):
            t = (ac[None, :, 0] * e[None, :, 1] - ac[None, :, 1] * e[None, :, 0]) / denom
            s = (ac[None, :, 0] * d[:, None, 1] - ac[None, :, 1] * d[:, None, 0]) / denom
            ok = (np.abs(denom) > 1e-12) & (t > 1e-6) & (s >= 0.0) & (s <= 1.0)
        t = np.where(ok, t, np.inf)
        idx = np.argmin(t, axis=1)
        cols = np.arange(len(idx))
        z = t[cols, idx]
        s = s[cols, idx]
        missing = ~np.isfinite(z)
        if np.any(missing):       # never in a closed plan; draw something far instead
            z[missing], idx[missing], s[missing] = 1e3, 0, 0.0
        return z, idx, s * self.wall_len[idx], d

    # --- drawing --------------------------------------------------------------------------
    def _maps(self, k: int, want_buffers: bool):
        cam = self.cam
        C, f, r = self.axes(k)
        z_w, widx, s_m, d = self.cast(C, f, r)
        h, Hc = self.h, self.plan.ceiling_height
        at = self.atlas
        W = cam.width
        # mip level per column for walls, from the texel footprint of one pixel
        fp_v = WALL_PPM * z_w / cam.fy
        ds = np.abs(np.gradient(s_m * WALL_PPM))
        same = np.concatenate([[True], widx[1:] == widx[:-1]]) & np.concatenate([widx[:-1] == widx[1:], [True]])
        fp_h = np.where(same, ds, fp_v)
        fp = np.maximum(fp_v, np.minimum(fp_h, 2.0 * fp_v))
        lw = np.clip(np.floor(np.log2(np.maximum(fp, 1e-6)) + 0.35), 0, LEVELS - 1).astype(int)
        sc = self.scales[lw]
        off = at.offsets[lw]
        ox = at.wall_origin[widx, 0]
        oy = at.wall_origin[widx, 1]
        col_x = ((ox + s_m * WALL_PPM) * sc - 0.5 + off[:, 0]).astype(np.float32)
        col_ky = (WALL_PPM * sc).astype(np.float32)
        col_y0 = ((oy + (Hc - h) * WALL_PPM) * sc - 0.5 + off[:, 1]).astype(np.float32)
        mapx = np.empty((cam.height, W), np.float32)
        mapy = np.empty((cam.height, W), np.float32)
        surface = depth = index = None
        if want_buffers:
            surface = np.empty((cam.height, W), np.int8)
            depth = np.empty((cam.height, W), np.float32)
            index = np.empty((cam.height, W), np.int32)
        for rows, plane_y, ratio, origin in ((self.bottom, h, FLOOR_RATIO, at.floor_origin),
                                            (self.top, h - Hc, CEIL_RATIO, at.ceil_origin)):
            yn = self.yn[rows]
            Y = (yn[:, None] * z_w[None, :]).astype(np.float32)        # camera y on the wall
            wx = np.broadcast_to(col_x[None, :], Y.shape)
            wy = Y * col_ky[None, :] + col_y0[None, :]
            zp = plane_y / yn                                          # depth of floor/ceiling
            ppm = ratio / RES
            fp_l = ppm * zp / cam.fx
            fp_r = ppm * zp * zp / (abs(plane_y) * cam.fy)
            lp = np.clip(np.floor(np.log2(np.maximum(np.sqrt(fp_l * fp_r), 1e-6)) + 0.35),
                         0, LEVELS - 1).astype(int)
            psc = self.scales[lp]
            poff = at.offsets[lp]
            kx = (zp * ppm * psc).astype(np.float32)
            bx = ((origin[0] + (C[0] - at.plan_corner[0]) * ppm) * psc - 0.5 + poff[:, 0]).astype(np.float32)
            by = ((origin[1] + (C[1] - at.plan_corner[1]) * ppm) * psc - 0.5 + poff[:, 1]).astype(np.float32)
            px = kx[:, None] * d[None, :, 0].astype(np.float32) + bx[:, None]
            py = kx[:, None] * d[None, :, 1].astype(np.float32) + by[:, None]
            if plane_y > 0:
                on_plane = Y > plane_y
            else:
                on_plane = Y < plane_y
            mapx[rows] = np.where(on_plane, px, wx)
            mapy[rows] = np.where(on_plane, py, wy)
            if want_buffers:
                surface[rows] = np.where(on_plane, FLOOR if plane_y > 0 else CEILING, WALL)
                depth[rows] = np.where(on_plane, zp[:, None].astype(np.float32),
                                       z_w[None, :].astype(np.float32))
                index[rows] = np.where(on_plane, -1, widx[None, :])
        return mapx, mapy, (z_w, C, f, r), (depth, surface, index)

    def _sprite(self, track: int, i: int, flip: bool):
        key = (track, i, flip)
        got = self.sprite_cache.get(key)
        if got is None:
            bgra = self.tracks[track].sprites[i].bgra
            if flip:
                bgra = bgra[:, ::-1]
            a = bgra[:, :, 3:4].astype(np.float32) / 255.0
            pre = np.concatenate([bgra[:, :, :3].astype(np.float32) * a, a], axis=2)
            # the ground truth's own mask: hard, so that (linearly) resampled its 0.5 level
            # lies on the sprite's pixel edges, i.e. the box edges are where the sprite's are
            hard = (bgra[:, :, 3] > 127).astype(np.float32)
            got = (np.ascontiguousarray(pre), hard, int(np.count_nonzero(hard)))
            if len(self.sprite_cache) > 512:
                self.sprite_cache.clear()
            self.sprite_cache[key] = got
        return got

    def person_state(self, person: Person, k: int):
        """Foot point (plan), sprite (track, index, flip) and the sprite's reference height
        in sprite pixels (its track's median for walkers) at frame k."""
        foot = person.position(k / self.fps)[0]
        frames = self.sprite_frames[person.pid]
        i = int(frames[k % len(frames)]) if len(frames) else 0
        flip = bool(self.flips[person.pid][k]) if person.pid in self.flips else False
        track = self.tracks[person.track]
        if person.kind == "walking":
            ref = float(np.median([s.bgra.shape[0] for s in track.sprites]))
        else:
            ref = float(track.sprites[i].bgra.shape[0])
        return foot, i, flip, ref

    def render(self, k: int, buffers: bool = False):
        """Frame k as BGR uint8, the people's ground truth (a PersonView per person), and
        with ``buffers`` the per-pixel Buffers."""
        cam = self.cam
        mapx, mapy, (z_w, C, f, r), (depth, surface, index) = self._maps(k, buffers)
        img = cv2.remap(self.atlas.image, mapx, mapy, cv2.INTER_LINEAR,
                        borderMode=cv2.BORDER_REPLICATE)
        owner = np.full((cam.height, cam.width), -1, np.int32)
        views = {}
        order = []
        for p in self.people:
            foot, i, flip, ref = self.person_state(p, k)
            v = foot - C
            zc = float(np.dot(v, f))
            xc = float(np.dot(v, r))
            order.append((zc, p, foot, i, flip, ref, xc))
        order.sort(key=lambda o: -o[0])
        full_counts = {}
        outline = {}      # the sprite's exact rectangle in the image, per person
        region_light = self.person_light
        for zc, p, foot, i, flip, ref, xc in order:
            if zc > 0.8:
                self._contact_shadow(img, foot, C, f, r, z_w)
        for zc, p, foot, i, flip, ref, xc in order:
            views[p.pid] = PersonView(p.pid, foot, None, 0.0)
            if zc < 0.35:
                continue
            pre, hard, count = self._sprite(p.track, i, flip)
            hs, ws = pre.shape[:2]
            scale_m = p.height / ref
            sx = cam.fx * scale_m / zc
            sy = cam.fy * scale_m / zc
            uf = cam.cx + cam.fx * xc / zc
            vf = cam.cy + cam.fy * self.h / zc
            left, right = uf - ws * sx / 2.0, uf + ws * sx / 2.0
            topv = vf - hs * sy
            if right < -1 or left > cam.width or topv > cam.height or vf < -1:
                full_counts[p.pid] = 1
                continue
            u0, u1 = int(math.floor(left)), int(math.ceil(right)) + 1
            v0, v1 = int(math.floor(topv)), int(math.ceil(vf)) + 1
            area = (u1 - u0) * (v1 - v0)
            if area > 3 * cam.width * cam.height:    # very close: warp the visible part only
                cu0, cu1 = max(0, u0), min(cam.width, u1)
                cv0, cv1 = max(0, v0), min(cam.height, v1)
                full = count * sx * sy
            else:
                cu0, cu1, cv0, cv1 = u0, u1, v0, v1
                full = None
            # sprite pixel (i, j) -> image (sx i + uf + (0.5 - ws/2) sx, sy j + vf + (0.5 - hs) sy):
            # the sprite's bottom edge centre lands on the foot point's projection (uf, vf)
            M = np.array([[sx, 0.0, uf + (0.5 - ws / 2.0) * sx - cu0],
                          [0.0, sy, vf + (0.5 - hs) * sy - cv0]])
            src, src_hard = pre, hard
            if sx < 1.0:       # shrink first, then the exact (sub-pixel) warp
                nw, nh = max(1, int(round(ws * sx))), max(1, int(round(hs * sy)))
                src = cv2.resize(pre, (nw, nh), interpolation=cv2.INTER_AREA)
                src_hard = cv2.resize(hard, (nw, nh), interpolation=cv2.INTER_AREA)
                M[0, 0] *= ws / float(nw)
                M[1, 1] *= hs / float(nh)
                M[0, 2] = uf + (0.5 * ws / nw - ws / 2.0) * sx - cu0
                M[1, 2] = vf + (0.5 * hs / nh - hs) * sy - cv0
                interp = cv2.INTER_LINEAR
            else:
                interp = cv2.INTER_CUBIC
            warped = cv2.warpAffine(src, M, (cu1 - cu0, cv1 - cv0), flags=interp,
                                    borderMode=cv2.BORDER_CONSTANT, borderValue=(0, 0, 0, 0))
            alpha = np.clip(warped[:, :, 3], 0.0, 1.0)
            cover = cv2.warpAffine(src_hard, M, (cu1 - cu0, cv1 - cv0), flags=cv2.INTER_LINEAR,
                                   borderMode=cv2.BORDER_CONSTANT, borderValue=0) >= 0.5
            if full is None:
                full = float(np.count_nonzero(cover))
            full_counts[p.pid] = max(1.0, full)
            outline[p.pid] = (left, topv, right, vf)
            # the part inside the image
            iu0, iu1 = max(0, cu0), min(cam.width, cu1)
            iv0, iv1 = max(0, cv0), min(cam.height, cv1)
            if iu1 <= iu0 or iv1 <= iv0:
                continue
            a = alpha[iv0 - cv0:iv1 - cv0, iu0 - cu0:iu1 - cu0]
            mine = cover[iv0 - cv0:iv1 - cv0, iu0 - cu0:iu1 - cu0]
            col = warped[iv0 - cv0:iv1 - cv0, iu0 - cu0:iu1 - cu0, :3]
            vis_cols = (zc < z_w[iu0:iu1]).astype(np.float32)
            a = a * vis_cols[None, :]
            mine = mine & (vis_cols[None, :] > 0)
            light = region_light.get(int(self.plan.region_at(foot)[0]), 1.0)
            gain = float(np.clip(0.55 + 0.5 * light, 0.85, 1.12))
            roi = img[iv0:iv1, iu0:iu1].astype(np.float32)
            roi *= (1.0 - a)[..., None]
            roi += col * (gain * vis_cols)[None, :, None]
            img[iv0:iv1, iu0:iu1] = np.clip(roi, 0, 255).astype(np.uint8)
            owner[iv0:iv1, iu0:iu1][mine] = p.pid
            if buffers:
                depth[iv0:iv1, iu0:iu1][mine] = zc
                surface[iv0:iv1, iu0:iu1][mine] = PERSON
                index[iv0:iv1, iu0:iu1][mine] = p.pid
        # people's ground truth from the final owner map
        if views:
            counts = np.bincount(owner.ravel() + 1, minlength=max(views) + 2)
            for pid, view in list(views.items()):
                n = int(counts[pid + 1])
                if n == 0:
                    continue
                ys, xs = np.nonzero(owner == pid)
                box = _visible_box((float(xs.min()) - 0.5, float(ys.min()) - 0.5,
                                    float(xs.max()) + 0.5, float(ys.max()) + 0.5),
                                   outline[pid], cam.width, cam.height)
                views[pid] = PersonView(pid, view.foot, box,
                                        float(min(1.0, n / full_counts.get(pid, n))))
        img = self._camera_effects(img, k)
        out_views = [views[p.pid] for p in self.people]
        if buffers:
            return img, out_views, Buffers(depth, surface, index)
        return img, out_views

    def _contact_shadow(self, img: np.ndarray, foot: np.ndarray, C: np.ndarray, f: np.ndarray,
                        r: np.ndarray, z_w: np.ndarray, radius: float = 0.32) -> None:
        """A soft darkening of the floor around a person's feet (floor pixels only)."""
        cam = self.cam
        ang = np.linspace(0, 2 * math.pi, 24, endpoint=False)
        ring = foot[None, :] + radius * np.stack([np.cos(ang), np.sin(ang) * 0.8], axis=1)
        v = ring - C[None, :]
        z = v @ f
        if np.min(z) < 0.3:
            return
        u = cam.cx + cam.fx * (v @ r) / z
        w = cam.cy + cam.fy * self.h / z
        sigma = max(0.8, 0.25 * (w.max() - w.min()))
        pad = int(math.ceil(3 * sigma)) + 2
        # drawn in a window that holds the whole blurred shadow, then cut to the image
        a0, a1 = int(math.floor(u.min())) - pad, int(math.ceil(u.max())) + pad
        b0, b1 = int(math.floor(w.min())) - pad, int(math.ceil(w.max())) + pad
        u0, u1 = max(0, a0), min(cam.width, a1)
        v0, v1 = max(0, b0), min(cam.height, b1)
        if u1 <= u0 or v1 <= v0 or (a1 - a0) * (b1 - b0) > cam.width * cam.height:
            return
        mask = np.zeros((b1 - b0, a1 - a0), np.float32)
        pts = np.round(np.stack([u - a0, w - b0], axis=1) * 16).astype(np.int32)
        cv2.fillPoly(mask, [pts.reshape(-1, 1, 2)], 1.0, cv2.LINE_AA, shift=4)
        mask = cv2.GaussianBlur(mask, (0, 0), sigma)[v0 - b0:v1 - b0, u0 - a0:u1 - a0]
        floor = (self.yn[v0:v1, None] * z_w[None, u0:u1]) > self.h
        mask *= floor
        roi = img[v0:v1, u0:u1].astype(np.float32)
        roi *= (1.0 - 0.45 * mask)[..., None]
        img[v0:v1, u0:u1] = roi.astype(np.uint8)

    def _camera_effects(self, img: np.ndarray, k: int) -> np.ndarray:
        img = cv2.GaussianBlur(img, (3, 3), 0.55)
        img = cv2.multiply(img, self.vignette, scale=float(self.exposure[k]) / 255.0)
        rng = np.random.default_rng([self.noise_seed, k])
        bank = self.noise_bank[int(rng.integers(0, len(self.noise_bank)))]
        oy, ox = int(rng.integers(0, 32)), int(rng.integers(0, 32))
        noise = bank[oy:oy + self.cam.height, ox:ox + self.cam.width]
        return cv2.addWeighted(img, 1.0, noise, 1.0, -128.0)
