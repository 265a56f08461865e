"""The mask rule (rescue_vslam.planning.occupancy): an obstacle is a non-zero colour that is
opaque; alpha is transparency (below half of full scale = free). Files of every layout an
image editor or a script writes (grey, grey+alpha, colour, colour+alpha, palette with a
transparent entry; 8 and 16 bits), and the planner's fail-closed size check."""

import struct
import zlib

import cv2
import numpy as np
import pytest
from hypothesis import given, settings, strategies as st
from hypothesis.extra import numpy as hnp
from PIL import Image

from rescue_vslam.errors import InputError
from rescue_vslam.io.media import read_mask
from rescue_vslam.planning.astar import astar
from rescue_vslam.planning.occupancy import (alpha_opaque, build_occupancy, fit_mask,
                                             obstacle_pixels, occupancy_for_frame)


def reference_obstacles(mask):
    """The rule pixel by pixel, written plainly."""
    mask = np.asarray(mask)
    if mask.ndim == 2:
        mask = mask[:, :, None]
    h, w, c = mask.shape
    top = 1.0 if mask.dtype.kind == "f" else float(np.iinfo(mask.dtype).max)
    out = np.zeros((h, w), bool)
    for y in range(h):
        for x in range(w):
            px = [float(v) for v in mask[y, x]]
            if c in (2, 4):
                colour, alpha = px[:-1], px[-1]
                out[y, x] = any(v != 0 for v in colour) and alpha >= top / 2.0
            else:
                out[y, x] = any(v != 0 for v in px)
    return out


masks = st.one_of(st.just(np.uint8), st.just(np.uint16)).flatmap(
    lambda dtype: hnp.arrays(dtype, st.tuples(st.integers(1, 12), st.integers(1, 12),
                                              st.sampled_from([1, 2, 3, 4])),
                             elements=st.sampled_from([0, 1, 127, 128, 255, 32767, 32768, 65535]
                                                      if dtype == np.uint16 else
                                                      [0, 1, 127, 128, 254, 255])))


@settings(max_examples=200, deadline=None)
@given(mask=masks)
def test_rule_matches_the_plain_reference(mask):
    assert np.array_equal(obstacle_pixels(mask), reference_obstacles(mask))
    if mask.shape[2] == 1:   # H x W x 1 and H x W are the same grey mask
        assert np.array_equal(obstacle_pixels(mask[:, :, 0]), obstacle_pixels(mask))


@settings(max_examples=100, deadline=None)
@given(mask=masks, rows=st.integers(1, 12), cols=st.integers(1, 12))
def test_transparent_is_free_and_opaque_is_the_colour(mask, rows, cols):
    c = mask.shape[2]
    if c not in (2, 4):
        return
    top = np.iinfo(mask.dtype).max
    clear = mask.copy()
    clear[:, :, -1] = 0
    assert not build_occupancy(clear, rows, cols).any()          # transparent anything: free
    solid = mask.copy()
    solid[:, :, -1] = top
    colour_only = solid[:, :, :-1]
    assert np.array_equal(build_occupancy(solid, rows, cols),     # opaque: the colour decides
                          build_occupancy(colour_only, rows, cols))


def test_alpha_threshold_is_half_scale():
    assert list(alpha_opaque(np.array([0, 127, 128, 255], np.uint8))) == [False, False, True, True]
    assert list(alpha_opaque(np.array([32767, 32768], np.uint16))) == [False, True]
    assert list(alpha_opaque(np.array([0.49, 0.5], np.float32))) == [False, True]
    assert list(alpha_opaque(np.array([False, True]))) == [False, True]


def test_bad_layouts_are_errors():
    with pytest.raises(ValueError, match="shape"):
        obstacle_pixels(np.zeros((4, 4, 5), np.uint8))
    with pytest.raises(ValueError, match="shape"):
        obstacle_pixels(np.zeros(7, np.uint8))
    with pytest.raises(ValueError, match="type"):
        obstacle_pixels(np.zeros((2, 2), dtype=object))


# files ----------------------------------------------------------------------------------

def editor_rgba(h=60, w=90):
    """What an image editor saves: opaque black = free, an opaque red wall, a red scribble
    made transparent (erased), and two half-transparent patches either side of the threshold."""
    rgba = np.zeros((h, w, 4), np.uint8)
    rgba[:, :, 3] = 255                       # opaque black everywhere: free
    rgba[20:30, 0:60] = (255, 0, 0, 255)      # opaque red wall: obstacle
    rgba[40:50, 10:30] = (255, 0, 0, 0)       # transparent red: free
    rgba[0:5, 70:80] = (0, 255, 0, 127)       # just under half: free
    rgba[50:55, 70:80] = (0, 0, 255, 128)     # half: obstacle
    return rgba


def test_rgba_png_from_an_image_editor(tmp_path):
    path = str(tmp_path / "mask.png")
    rgba = editor_rgba()
    Image.fromarray(rgba, "RGBA").save(path)
    assert cv2.imread(path, cv2.IMREAD_UNCHANGED).shape == (60, 90, 4)
    mask = read_mask(path, 90, 60)
    want = np.zeros((60, 90), np.uint8)
    want[20:30, 0:60] = 1
    want[50:55, 70:80] = 1
    assert np.array_equal(mask, want)
    # the old rule (any non-zero channel, alpha included) made every cell an obstacle
    assert rgba.max(axis=2).all()
    occ = build_occupancy(mask, 6, 9)
    assert occ.sum() == 6 + 1 and occ[2, :6].all() and occ[5, 7]
    # the bottom-centre start reaches the top row around the wall's right end
    assert astar(occ, (5, 4), (0, 4)) is not None


def test_16_bit_grey_png(tmp_path):
    path = str(tmp_path / "mask16.png")
    grey = np.zeros((40, 50), np.uint16)
    grey[5, 7] = 1                            # the faintest 16-bit value is still an obstacle
    grey[30:35, 10:20] = 65535
    assert cv2.imwrite(path, grey)
    assert cv2.imread(path, cv2.IMREAD_UNCHANGED).dtype == np.uint16
    assert np.array_equal(read_mask(path, 50, 40), (grey != 0).astype(np.uint8))


def test_16_bit_bgra_png(tmp_path):
    path = str(tmp_path / "mask16a.png")
    bgra = np.zeros((20, 30, 4), np.uint16)
    bgra[:, :, 3] = 65535
    bgra[0:10, 0:10, 2] = 40000
    bgra[10:20, 0:10, 2] = 40000
    bgra[10:20, 0:10, 3] = 32767              # just under half of 16 bits: free
    assert cv2.imwrite(path, bgra)
    want = np.zeros((20, 30), np.uint8)
    want[0:10, 0:10] = 1
    assert np.array_equal(read_mask(path, 30, 20), want)


def test_grey_alpha_png(tmp_path):
    # cv2 cannot write a 2-channel PNG (imwrite takes 1, 3 or 4 channels); PIL's LA can, and
    # cv2 reads it back as 4 channels (grey copied into B, G, R; alpha last)
    la = np.zeros((30, 40, 2), np.uint8)
    la[:, :, 1] = 255
    la[0:10, :, 0] = 200                      # opaque grey: obstacle
    la[20:30, :, 0] = 200
    la[20:30, :, 1] = 0                       # transparent grey: free
    path = str(tmp_path / "la.png")
    Image.fromarray(la, "LA").save(path)
    with pytest.raises(cv2.error):
        cv2.imwrite(str(tmp_path / "la_cv.png"), la)
    want = np.zeros((30, 40), np.uint8)
    want[0:10] = 1
    assert np.array_equal(read_mask(path, 40, 30), want)
    assert np.array_equal(obstacle_pixels(la), want.astype(bool))   # the 2-channel array too


def png_bytes(pixels, colour_type, bit_depth):
    """A minimal PNG (no filter, one IDAT) of big-endian samples: what PIL cannot write for
    16-bit grey + alpha."""
    h, w = pixels.shape[:2]
    raw = b"".join(b"\x00" + pixels[y].astype(">u2" if bit_depth == 16 else "u1").tobytes()
                   for y in range(h))

    def chunk(kind, data):
        return (struct.pack(">I", len(data)) + kind + data
                + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF))
    return (b"\x89PNG\r\n\x1a\n"
            + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, bit_depth, colour_type, 0, 0, 0))
            + chunk(b"IDAT", zlib.compress(raw)) + chunk(b"IEND", b""))


def test_16_bit_grey_alpha_png(tmp_path):
    la = np.zeros((12, 16, 2), np.uint16)
    la[:, :, 0] = 1000
    la[:6, :, 1] = 65535                      # top half opaque, bottom half transparent
    path = tmp_path / "la16.png"
    path.write_bytes(png_bytes(la, 4, 16))
    decoded = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    assert decoded is not None and decoded.dtype == np.uint16
    want = np.zeros((12, 16), np.uint8)
    want[:6] = 1
    assert np.array_equal(read_mask(str(path), 16, 12), want)


def test_palette_png_with_a_transparent_entry(tmp_path):
    pal = Image.new("P", (20, 10), 0)
    pal.putpalette([0, 0, 0, 255, 0, 0, 0, 255, 0] + [0] * (256 * 3 - 9))
    for x in range(10):
        pal.putpixel((x, 2), 1)               # red: obstacle
        pal.putpixel((x, 7), 2)               # green, the transparent entry: free
    path = str(tmp_path / "pal.png")
    pal.save(path, transparency=2)
    want = np.zeros((10, 20), np.uint8)
    want[2, :10] = 1
    assert np.array_equal(read_mask(path, 20, 10), want)


def test_bgr_and_grey_files_keep_any_non_zero(tmp_path):
    bgr = np.zeros((10, 10, 3), np.uint8)
    bgr[3, 4, 0] = 1
    path = str(tmp_path / "bgr.png")
    cv2.imwrite(path, bgr)
    assert read_mask(path, 10, 10).sum() == 1 and read_mask(path, 10, 10)[3, 4] == 1


# size: fail closed ----------------------------------------------------------------------

def test_file_of_another_size_is_an_input_error_unless_resized(tmp_path):
    path = str(tmp_path / "small.png")
    Image.fromarray(editor_rgba(30, 45), "RGBA").save(path)
    with pytest.raises(InputError, match="45x30 but the frame is 90x60.*--resize-mask"):
        read_mask(path, 90, 60)
    scaled = read_mask(path, 90, 60, resize=True)
    small = reference_obstacles(editor_rgba(30, 45)).astype(np.uint8)
    assert np.array_equal(scaled, cv2.resize(small, (90, 60), interpolation=cv2.INTER_NEAREST))
    assert scaled[40:60, 0:120].all() and not scaled[0:40].any()   # the wall, doubled


@settings(max_examples=100, deadline=None)
@given(h=st.integers(1, 40), w=st.integers(1, 40), fh=st.integers(1, 40), fw=st.integers(1, 40),
       rows=st.integers(1, 15), cols=st.integers(1, 15), seed=st.integers(0, 10 ** 6))
def test_mask_of_another_size_is_never_planned_free(h, w, fh, fw, rows, cols, seed):
    mask = (np.random.default_rng(seed).random((h, w)) < 0.2).astype(np.uint8) * 255
    occ, problem = occupancy_for_frame(mask, fw, fh, rows, cols, resize=False)
    if (h, w) == (fh, fw):
        assert problem is None and np.array_equal(occ, build_occupancy(mask, rows, cols))
    else:
        assert problem == "mask is %dx%d but the frame is %dx%d" % (w, h, fw, fh)
        assert occ.shape == (rows, cols) and occ.all()            # all blocked, never free
    occ, problem = occupancy_for_frame(mask, fw, fh, rows, cols, resize=True)
    assert problem is None
    nearest = cv2.resize(mask, (fw, fh), interpolation=cv2.INTER_NEAREST)
    assert np.array_equal(occ, build_occupancy(nearest, rows, cols))


def test_blocked_grid_leaves_only_start_and_goal():
    occ, problem = occupancy_for_frame(np.zeros((10, 10), np.uint8), 20, 20, 30, 30, False)
    assert problem and occ.all()
    assert astar(occ, (29, 15), (0, 15)) is None       # nobody far is reachable
    assert astar(occ, (29, 15), (28, 15)) == [(29, 15), (28, 15)]   # start, goal enterable


def test_no_mask_is_free_and_fit_mask_keeps_the_rule():
    occ, problem = occupancy_for_frame(None, 20, 20, 5, 5, False)
    assert problem is None and not occ.any()
    rgba = editor_rgba()
    obstacles, problem = fit_mask(rgba, 90, 60, False)
    assert problem is None and np.array_equal(obstacles, reference_obstacles(rgba))
