import cv2
import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from rescue_vslam.errors import InputError
from rescue_vslam.slam.camera import PinholeCamera
from rescue_vslam.slam.features import (OrbExtractor, hamming, hamming_matrix, match_knn_ratio,
                                        pyramid_to_image_maps)
from rescue_vslam.slam.place_recognition import (KeyframeDatabase, Vocabulary, train_vocabulary)

import synthetic


def _image(seed=0, pose_x=0.0):
    planes = synthetic.room(seed)
    return synthetic.render(planes, synthetic.look_pose(np.array([pose_x, 0.0, 0.0]), 0.3))


def test_grid_spreads_keypoints_over_the_image():
    img = _image()
    # make one corner far more textured than the rest: plain ORB crowds there, the grid does not
    noise = np.random.default_rng(0).integers(0, 255, (120, 160)).astype(np.uint8)
    img[:120, :160] = noise
    cam = PinholeCamera(synthetic.FX, synthetic.FY, synthetic.CX, synthetic.CY)
    frame = OrbExtractor(n_features=800).extract(img, cam)
    plain = cv2.ORB_create(800).detect(img, None)
    in_corner = lambda xy: np.mean((xy[:, 0] < 160) & (xy[:, 1] < 120))  # noqa: E731
    plain_xy = np.array([k.pt for k in plain])
    assert len(frame) >= 600
    assert in_corner(frame.uv) < in_corner(plain_xy)
    assert len(np.unique(frame.octave)) >= 4  # a real scale pyramid


def _opencv_pyramid(image, scale_factor, n_levels):
    """The level images as OpenCV's ORB builds them: each resized from the one below to
    round(size / scale^L) pixels (linear, exact)."""
    h, w = image.shape
    levels = [image]
    for level in range(1, n_levels):
        s = np.float32(scale_factor) ** level
        size = (int(np.rint(np.float32(w) / s)), int(np.rint(np.float32(h) / s)))
        levels.append(cv2.resize(levels[-1], size, interpolation=cv2.INTER_LINEAR_EXACT))
    return levels


def _centroid(img):
    ys, xs = np.mgrid[0:img.shape[0], 0:img.shape[1]]
    return np.array([(img * xs).sum(), (img * ys).sum()]) / img.sum()


@settings(max_examples=15, deadline=None)
@given(size=st.sampled_from([(920, 278), (1226, 370), (926, 370), (640, 480)]),
       fx=st.integers(300, 700), fy=st.integers(350, 650))
def test_pyramid_maps_put_a_level_position_where_it_is_in_the_image(size, fx, fy):
    """A smooth blob at a known place: its centre found in every pyramid level and mapped by
    pyramid_to_image_maps lands on the true place within 0.05 px; OpenCV's own mapping
    (x_L * 1.2^L) misses it by the half pixel and the rounding of the level sizes."""
    w, h = size
    # the place in thousandths of the image (integers: float draws here sometimes tripped
    # hypothesis's data_too_large health check, 2 runs of 6)
    x0, y0 = fx / 1000.0 * w, fy / 1000.0 * h
    ys, xs = np.mgrid[0:h, 0:w]
    blob = np.exp(-((xs - x0) ** 2 + (ys - y0) ** 2) / (2 * 14.0 ** 2)).astype(np.float32)
    maps = pyramid_to_image_maps(w, h, 1.2, 8)
    naive_err = []
    for level, img in enumerate(_opencv_pyramid(blob, 1.2, 8)):
        cx, cy = _centroid(img.astype(np.float64))
        ax, bx, ay, by = maps[level]
        assert abs(ax * cx + bx - x0) < 0.05 and abs(ay * cy + by - y0) < 0.05, level
        s = 1.2 ** level
        naive_err.append(max(abs(cx * s - x0), abs(cy * s - y0)))
    assert max(naive_err) > 0.5  # what the correction is for


def test_hamming_matches_opencv():
    rng = np.random.default_rng(1)
    a = rng.integers(0, 256, (50, 32), dtype=np.uint8)
    b = rng.integers(0, 256, (60, 32), dtype=np.uint8)
    M = hamming_matrix(a, b)
    assert M.shape == (50, 60)
    assert np.array_equal(hamming(a, b[:50]), np.diag(M[:, :50]))
    assert M[3, 7] == cv2.norm(a[3:4], b[7:8], cv2.NORM_HAMMING)


def test_knn_ratio_matching_finds_true_pairs():
    rng = np.random.default_rng(2)
    a = rng.integers(0, 256, (200, 32), dtype=np.uint8)
    perm = rng.permutation(200)
    b = a[perm].copy()
    pairs = match_knn_ratio(a, b, 0.8, 64)
    assert len(pairs) > 190
    assert np.all(perm[pairs[:, 1]] == pairs[:, 0])


def test_shipped_vocabulary_and_inverted_file():
    vocab = Vocabulary.load()
    assert 500 <= len(vocab) <= 5000
    cam = PinholeCamera(synthetic.FX, synthetic.FY, synthetic.CX, synthetic.CY)
    ex = OrbExtractor(n_features=1000)
    db = KeyframeDatabase(vocab)
    views = {}
    for kf_id, seed in enumerate(range(6)):
        bow, _ = vocab.bow(ex.extract(_image(seed), cam).desc)
        views[kf_id] = bow
        db.add(kf_id, bow)
    assert Vocabulary.score(views[0], views[0]) == 1.0 or abs(Vocabulary.score(views[0], views[0]) - 1) < 1e-9
    query, _ = vocab.bow(ex.extract(_image(3, pose_x=0.05), cam).desc)
    best = db.query(query, max_results=3)
    assert best[0][0] == 3
    assert best[0][1] > best[1][1] + 0.1
    assert db.last_query_scored <= len(db)


def test_train_vocabulary_small():
    rng = np.random.default_rng(3)
    centres = rng.integers(0, 256, (5, 32), dtype=np.uint8)
    sets = []
    for _ in range(4):
        d = np.repeat(centres, 40, axis=0)
        flip = rng.random(d.shape) < 0.02
        sets.append(np.where(flip, d ^ np.uint8(1), d).astype(np.uint8))
    vocab = train_vocabulary(sets, k=12, iterations=6, seed=0)
    words = vocab.assign(np.concatenate(sets))
    # every word serves one true cluster only (clusters are ~128 bits apart)
    truth = np.tile(np.repeat(np.arange(5), 40), 4)
    for w in np.unique(words):
        assert len(np.unique(truth[words == w])) == 1
    assert vocab.idf.shape == (12,)


def _hamming_to(desc, words):
    return np.unpackbits(desc[:, None, :] ^ words[None, :, :], axis=2).sum(axis=2)


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 10 ** 6), n_words=st.integers(4, 60), n_coarse=st.integers(1, 6))
def test_coarse_assignment_is_the_nearest_word_under_the_nearest_centre(seed, n_words, n_coarse):
    rng = np.random.default_rng(seed)
    words = rng.integers(0, 256, (n_words, 32), dtype=np.uint8)
    coarse = rng.integers(0, 256, (n_coarse, 32), dtype=np.uint8)
    word_coarse = _hamming_to(words, coarse).argmin(axis=1)
    vocab = Vocabulary(words, np.ones(n_words), coarse, word_coarse)
    desc = rng.integers(0, 256, (50, 32), dtype=np.uint8)
    got = vocab.assign(desc)
    d_coarse = _hamming_to(desc, coarse)
    d_words = _hamming_to(desc, words)
    live = np.unique(word_coarse)  # centres with no word under them are never descended
    for i, w in enumerate(got.tolist()):
        c = word_coarse[w]
        assert d_coarse[i, c] == d_coarse[i, live].min()     # under a nearest centre
        assert d_words[i, w] == d_words[i, word_coarse == c].min()  # nearest word there
    flat = Vocabulary(words, np.ones(n_words)).assign(desc)
    assert np.array_equal(d_words[np.arange(50), flat], d_words.min(axis=1))


def test_vocabulary_with_coarse_level_round_trips_and_bad_files_are_refused(tmp_path):
    rng = np.random.default_rng(0)
    sets = [rng.integers(0, 256, (300, 32), dtype=np.uint8) for _ in range(3)]
    vocab = train_vocabulary(sets, k=40, iterations=3, coarse=4)
    assert vocab.coarse.shape == (4, 32) and set(vocab.word_coarse.tolist()) <= set(range(4))
    path = str(tmp_path / "v.npz")
    vocab.save(path)
    back = Vocabulary.load(path)
    assert np.array_equal(back.assign(sets[0]), vocab.assign(sets[0]))
    np.savez(str(tmp_path / "bad.npz"), words=vocab.words, idf=vocab.idf, coarse=vocab.coarse,
             word_coarse=vocab.word_coarse + 4)
    with pytest.raises(InputError, match="word_coarse"):
        Vocabulary.load(str(tmp_path / "bad.npz"))
    np.savez(str(tmp_path / "half.npz"), words=vocab.words, idf=vocab.idf, coarse=vocab.coarse)
    with pytest.raises(InputError, match="go together"):
        Vocabulary.load(str(tmp_path / "half.npz"))


def test_shipped_vocabulary_has_a_coarse_level():
    vocab = Vocabulary.load()
    assert vocab.coarse is not None and len(vocab.coarse) == 16
    sizes = np.bincount(vocab.word_coarse, minlength=16)
    assert sizes.min() > 0 and sizes.max() < len(vocab) // 4  # each descriptor meets < 1/4


def test_vocabulary_records_its_patch_and_the_system_refuses_another(tmp_path):
    """A vocabulary knows the ORB patch it was trained on (older files: OpenCV's default 31);
    the shipped ones (31, 23) are found by the configured patch, and a SLAM system given a
    vocabulary of another patch, or a patch with none shipped, stops at start with one line
    naming the key."""
    from rescue_vslam.slam import SlamSystem, load_params
    params = load_params(overrides={"threaded": False})
    assert Vocabulary.load(None, params.orb_patch_size).patch_size == params.orb_patch_size
    assert Vocabulary.load(None, 23).patch_size == 23  # the other shipped one
    cam = PinholeCamera(synthetic.FX, synthetic.FY, synthetic.CX, synthetic.CY)
    small = SlamSystem(cam, load_params(overrides={"threaded": False, "orb_patch_size": 23,
                                                   "orb_edge_threshold": 14}))
    assert small.vocabulary.patch_size == 23 and small.extractor.orb.getPatchSize() == 23
    with pytest.raises(InputError, match="orb_patch_size"):
        SlamSystem(cam, load_params(overrides={"threaded": False, "orb_patch_size": 25}))
    rng = np.random.default_rng(0)
    vocab = train_vocabulary([rng.integers(0, 256, (200, 32), dtype=np.uint8)], k=10,
                             iterations=2)
    vocab.patch_size = 17
    path = str(tmp_path / "v17.npz")
    vocab.save(path)
    assert Vocabulary.load(path).patch_size == 17
    np.savez(str(tmp_path / "old.npz"), words=vocab.words, idf=vocab.idf)
    assert Vocabulary.load(str(tmp_path / "old.npz")).patch_size == 31
    with pytest.raises(InputError, match="orb_patch_size") as info:
        SlamSystem(cam, load_params(overrides={"threaded": False, "vocabulary": path}))
    assert "\n" not in str(info.value) and "17" in str(info.value)


def test_extractor_keeps_keypoints_off_the_configured_border():
    """No keypoint nearer a level's edge than the border at that level (scaled to the image);
    a smaller border lets keypoints come nearer the edge."""
    img = _image()
    cam = PinholeCamera(synthetic.FX, synthetic.FY, synthetic.CX, synthetic.CY)
    h, w = img.shape[:2]
    near = {}
    for edge in (8, 19):
        f = OrbExtractor(n_features=1500, edge_threshold=edge).extract(img, cam)
        s = f.scale_factor ** f.octave
        gap = np.minimum.reduce([f.uv[:, 0], f.uv[:, 1], w - 1 - f.uv[:, 0], h - 1 - f.uv[:, 1]])
        assert np.all(gap >= edge * s - 2 * s), edge  # a level pixel of rounding either way
        near[edge] = int(np.sum(gap < 19))
    assert near[8] > near[19] == 0
