"""The vectorised or memoised paths give exactly what the plain ones give (speed is measured in
bench/, never here)."""

import numpy as np

from rescue_vslam.slam.features import Frame, match_knn_ratio
from rescue_vslam.slam.tracking import PointNeighbours


def _descriptors(rng, n, base=None, flips=0):
    if base is None:
        return rng.integers(0, 256, (n, 32), dtype=np.uint8)
    out = base[rng.integers(0, len(base), n)].copy()
    bits = np.unpackbits(out, axis=1)
    for row in bits:
        row[rng.integers(0, 256, flips)] ^= 1
    return np.packbits(bits, axis=1)


def test_point_neighbours_match_the_plain_knn_ratio_test():
    rng = np.random.default_rng(3)
    frame_desc = _descriptors(rng, 300)
    # map descriptors near the frame's (some exact copies: ties between keypoints), and noise
    frame_desc[10] = frame_desc[11]
    desc = np.concatenate([_descriptors(rng, 200, frame_desc, flips=12),
                           _descriptors(rng, 100), frame_desc[[10, 11, 12]]])
    frame = Frame(0, 0.0, rng.random((300, 2)) * 100, np.zeros(300, dtype=np.int64),
                  frame_desc, 1.2, (100, 100))
    nb = PointNeighbours(frame, desc)
    n_pairs = 0
    for trial in range(6):  # overlapping point sets, as the keyframes tried on one frame
        pids = rng.choice(len(desc), size=120, replace=False)
        if trial == 5:
            pids = np.r_[pids, pids[:5]]  # a point twice
        ratio, max_dist = (0.75, 64) if trial % 2 else (0.9, 80)
        got = nb.match(pids, ratio, max_dist)
        want = match_knn_ratio(desc[pids], frame_desc, ratio, max_dist, mutual=False)
        np.testing.assert_array_equal(got, want)
        n_pairs += len(want)
    assert n_pairs > 100  # the test compares real matches, not two empty lists
    assert len(nb.nn) < 6 * 120  # and points met before were not searched again


def test_point_neighbours_with_too_few_descriptors_match_nothing():
    rng = np.random.default_rng(0)
    frame = Frame(0, 0.0, np.zeros((1, 2)), np.zeros(1, dtype=np.int64),
                  _descriptors(rng, 1), 1.2, (10, 10))
    nb = PointNeighbours(frame, _descriptors(rng, 5))
    assert nb.match(np.arange(5), 0.9, 80).shape == (0, 2)


def _plain_query(vectors, bow, exclude, min_score, max_results):
    """The keyframe database's query as a walk over word lists (what the table replaced)."""
    from rescue_vslam.slam.place_recognition import Vocabulary
    inverted = {}
    for kf_id, vec in vectors.items():
        for w in vec:
            inverted.setdefault(w, set()).add(kf_id)
    shared = {}
    for w in bow:
        for kf_id in inverted.get(w, ()):
            if kf_id not in exclude:
                shared[kf_id] = shared.get(kf_id, 0) + 1
    if not shared:
        return []
    best = max(shared.values())
    scored = [(k, Vocabulary.score(bow, vectors[k])) for k, c in shared.items()
              if c >= 0.8 * best]
    scored = [ks for ks in scored if ks[1] >= min_score]
    scored.sort(key=lambda ks: (-ks[1], ks[0]))
    return scored[:max_results]


def test_keyframe_database_queries_as_the_word_lists_did():
    from rescue_vslam.slam.place_recognition import KeyframeDatabase, Vocabulary
    rng = np.random.default_rng(5)
    n_words = 300
    vocab = Vocabulary(rng.integers(0, 256, (n_words, 32), dtype=np.uint8),
                       rng.random(n_words) + 0.01)

    def random_bow(centre):
        # keyframes of one place share most of their words
        words = np.unique(np.r_[centre[rng.random(len(centre)) < 0.7],
                                rng.integers(0, n_words, 20)])
        w = rng.random(len(words))
        return dict(zip(words.tolist(), (w / w.sum()).tolist()))

    places = [rng.choice(n_words, 80, replace=False) for _ in range(4)]
    db = KeyframeDatabase(vocab)
    vectors = {}
    for kf_id in range(40):  # more than the table's first rows: it grows
        bow = random_bow(places[kf_id % 4])
        db.add(kf_id, bow)
        vectors[kf_id] = bow
        if kf_id % 7 == 6:  # culled keyframes leave the database; their rows are reused
            db.erase(kf_id - 3)
            del vectors[kf_id - 3]
    assert len(db) == len(vectors)
    n_found = 0
    for q in range(12):
        bow = random_bow(places[q % 4])
        exclude = set(rng.choice(40, 5, replace=False).tolist())
        got = db.query(bow, exclude, min_score=0.05 * (q % 3), max_results=5)
        want = _plain_query(vectors, bow, exclude, 0.05 * (q % 3), 5)
        assert got == want  # ids and scores to the last bit
        n_found += len(got)
        for kf_id in list(vectors)[:3]:
            assert db.score(bow, np.array(list(bow)), np.array(list(bow.values())), kf_id) \
                == Vocabulary.score(bow, vectors[kf_id])
    assert n_found > 20
    assert db.query({}, max_results=5) == []
