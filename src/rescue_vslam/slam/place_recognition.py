"""Bag of binary words: a vocabulary of ORB words (k-majority clustering) with a coarse level
above them (a descriptor goes to its nearest coarse centre, then to the nearest word under it,
as DBoW2 descends its tree), tf-idf BoW vectors, and a keyframe database with an inverted
file, so a query only scores the keyframes that share words with it instead of scanning every
keyframe."""

import os
from typing import Dict, Iterable, List, Optional, Tuple

import cv2
import numpy as np

from rescue_vslam.errors import InputError

DEFAULT_VOCABULARY = os.path.join(os.path.dirname(os.path.abspath(__file__)), "data",
                                  "orb_vocabulary.npz")  # for OpenCV's default 31-pixel patch


def shipped_vocabulary(patch_size: int = 31) -> str:
    """Path of the vocabulary shipped for ORB descriptors of ``patch_size`` pixels (31: the
    default file; others ``orb_vocabulary_patch<N>.npz`` beside it, where one was trained)."""
    if patch_size == 31:
        return DEFAULT_VOCABULARY
    return os.path.join(os.path.dirname(DEFAULT_VOCABULARY),
                        "orb_vocabulary_patch%d.npz" % patch_size)


def nearest(desc: np.ndarray, centres: np.ndarray) -> np.ndarray:
    """Index of the nearest centre (Hamming distance) of each binary descriptor."""
    if len(desc) == 0:
        return np.zeros(0, dtype=np.int64)
    _, idx = cv2.batchDistance(desc, centres, cv2.CV_32S, normType=cv2.NORM_HAMMING, K=1)
    return idx.ravel().astype(np.int64)


class Vocabulary:
    """Words (K, 32) uint8 and idf weights (K,); with ``coarse`` centres (C, 32) and each
    word's ``word_coarse`` index (K,), a descriptor is compared with the C centres and the
    words under its centre only (~K/C) instead of all K words."""

    def __init__(self, words: np.ndarray, idf: np.ndarray, coarse: Optional[np.ndarray] = None,
                 word_coarse: Optional[np.ndarray] = None, patch_size: int = 31) -> None:
        self.words = np.ascontiguousarray(words, dtype=np.uint8)
        self.idf = np.asarray(idf, dtype=np.float64)
        self.coarse = None if coarse is None else np.ascontiguousarray(coarse, dtype=np.uint8)
        self.word_coarse = None if word_coarse is None else np.asarray(word_coarse, np.int64)
        self.patch_size = int(patch_size)  # the ORB patch of the descriptors it was trained on
        self._under = []  # type: List[np.ndarray]
        self._live = np.zeros(0, dtype=np.int64)  # coarse centres with words under them
        if self.coarse is not None:
            self._under = [np.flatnonzero(self.word_coarse == c) for c in range(len(self.coarse))]
            self._live = np.flatnonzero([len(u) > 0 for u in self._under])

    def __len__(self) -> int:
        return len(self.words)

    def assign(self, desc: np.ndarray) -> np.ndarray:
        """Word id of each descriptor: the nearest word (flat), or the nearest word under the
        nearest coarse centre (of those with words under them)."""
        if self.coarse is None or len(desc) == 0:
            return nearest(desc, self.words)
        top = self._live[nearest(desc, self.coarse[self._live])]
        out = np.empty(len(desc), dtype=np.int64)
        for c in np.unique(top).tolist():
            rows = np.flatnonzero(top == c)
            under = self._under[c]
            out[rows] = under[nearest(desc[rows], self.words[under])]
        return out

    def bow(self, desc: np.ndarray) -> Tuple[Dict[int, float], np.ndarray]:
        """L1-normalised tf-idf vector {word: weight} and the word of each descriptor."""
        words = self.assign(desc)
        if len(words) == 0:
            return {}, words
        counts = np.bincount(words, minlength=len(self.words)).astype(np.float64)
        nz = np.flatnonzero(counts)
        w = counts[nz] / len(words) * self.idf[nz]
        total = w.sum()
        if total <= 0:
            return {}, words
        w /= total
        return dict(zip(nz.tolist(), w.tolist())), words

    @staticmethod
    def score(a: Dict[int, float], b: Dict[int, float]) -> float:
        """DBoW2's L1 score: 1 - |a - b|_1 / 2, in [0, 1]."""
        if len(a) > len(b):
            a, b = b, a
        s = 0.0
        for w, va in a.items():
            vb = b.get(w)
            if vb is not None:
                s += abs(va) + abs(vb) - abs(va - vb)
        return s / 2.0

    def save(self, path: str) -> None:
        tmp = path + ".tmp.npz"
        extra = {} if self.coarse is None else {"coarse": self.coarse,
                                                 "word_coarse": self.word_coarse}
        np.savez_compressed(tmp, words=self.words, idf=self.idf,
                            patch_size=np.array(self.patch_size), **extra)
        os.replace(tmp, path)

    @classmethod
    def load(cls, path: Optional[str] = None, patch_size: int = 31) -> "Vocabulary":
        """The vocabulary at ``path``, or (None) the one shipped for ``patch_size``."""
        if path is None:
            path = shipped_vocabulary(patch_size)
            if not os.path.isfile(path):
                shipped = sorted(p for p in range(2, 256) if os.path.isfile(shipped_vocabulary(p)))
                raise InputError("config key 'orb_patch_size': no vocabulary is shipped for "
                                 "%d-pixel ORB patches (shipped: %s); train one with python "
                                 "-m rescue_vslam.tools.train_vocabulary --patch-size %d and set "
                                 "'vocabulary'" % (patch_size, ", ".join(map(str, shipped)),
                                                   patch_size))
        if not os.path.isfile(path):
            raise InputError("vocabulary file not found: %s" % path)
        try:
            data = np.load(path)
            words, idf = data["words"], data["idf"]
            coarse = data["coarse"] if "coarse" in data.files else None
            word_coarse = data["word_coarse"] if "word_coarse" in data.files else None
            # files from before the patch was recorded were all trained on OpenCV's default 31
            patch = int(data["patch_size"]) if "patch_size" in data.files else 31
        except (OSError, KeyError, ValueError) as exc:
            raise InputError("vocabulary file unreadable: %s (%s)" % (path, exc))
        if words.ndim != 2 or words.shape[1] != 32 or len(idf) != len(words):
            raise InputError("vocabulary file %s: needs words (K, 32) and idf (K,)" % path)
        if (coarse is None) != (word_coarse is None) or (coarse is not None and (
                coarse.ndim != 2 or coarse.shape[1] != 32 or len(word_coarse) != len(words)
                or word_coarse.min() < 0 or word_coarse.max() >= len(coarse))):
            raise InputError("vocabulary file %s: coarse (C, 32) and word_coarse (K,) with "
                             "indices below C go together" % path)
        return cls(words, idf, coarse, word_coarse, patch)


def vocabulary_for(params) -> Vocabulary:
    """The vocabulary SLAM parameters ask for (``vocabulary``, or the one shipped for
    ``orb_patch_size``), checked against that patch: the one way the library, the CLI and the
    node load it."""
    vocabulary = Vocabulary.load(params.vocabulary, params.orb_patch_size)
    check_vocabulary_patch(vocabulary, params.orb_patch_size)
    return vocabulary


def check_vocabulary_patch(vocabulary: Vocabulary, patch_size: int) -> None:
    """Descriptors of another ORB patch (another size, or 31's learned pattern against a random
    one) land on unrelated words: place recognition would fail quietly, so refuse at start."""
    if vocabulary.patch_size != patch_size:
        raise InputError("config key 'orb_patch_size': %d, but the vocabulary was trained on "
                         "%d-pixel ORB patches (set 'vocabulary' to one trained with "
                         "python -m rescue_vslam.tools.train_vocabulary --patch-size %d)"
                         % (patch_size, vocabulary.patch_size, patch_size))


def k_majority(desc: np.ndarray, k: int, iterations: int, rng: np.random.Generator
               ) -> np.ndarray:
    """k-means for binary descriptors: Hamming distance, bitwise majority as the centre."""
    k = min(k, len(desc))
    centres = desc[rng.choice(len(desc), k, replace=False)].copy()
    bits = np.unpackbits(desc, axis=1)
    for _ in range(iterations):
        assign = nearest(desc, centres)
        sums = np.zeros((k, 256), dtype=np.int64)
        np.add.at(sums, assign, bits)
        counts = np.bincount(assign, minlength=k)
        empty = counts == 0
        maj = (sums * 2 > counts[:, None]).astype(np.uint8)
        new = np.packbits(maj, axis=1)
        new[empty] = desc[rng.choice(len(desc), int(empty.sum()), replace=False)]
        centres = new
    return centres


def train_vocabulary(descriptor_sets: List[np.ndarray], k: int = 1000, iterations: int = 8,
                     seed: int = 0, coarse: int = 0) -> Vocabulary:
    """k words by k-majority clustering of the descriptors; with ``coarse`` > 0, that many
    coarse centres clustered from the words, each word under its nearest one. idf from the
    images the descriptor sets came from, counted with the final assignment."""
    rng = np.random.default_rng(seed)
    words = k_majority(np.concatenate(descriptor_sets, axis=0), k, iterations, rng)
    centres = k_majority(words, coarse, iterations, rng) if coarse > 0 else None
    vocab = Vocabulary(words, np.ones(len(words)), centres,
                       None if centres is None else nearest(words, centres))
    vocab.idf = idf_over(vocab, descriptor_sets)
    return vocab


def idf_over(vocab: Vocabulary, descriptor_sets: List[np.ndarray]) -> np.ndarray:
    """Inverse document frequency of each word over images (one descriptor set per image)."""
    df = np.zeros(len(vocab))
    for d in descriptor_sets:
        df[np.unique(vocab.assign(d))] += 1
    return np.log(len(descriptor_sets) / np.maximum(df, 1.0)) + 1e-3


class KeyframeDatabase:
    """Inverted file: which keyframes hold each word, as a keyframe x word table of booleans
    (a query counts every keyframe's shared words in one gather instead of walking the word
    lists), and each keyframe's BoW vector, also kept as arrays for scoring."""

    def __init__(self, vocabulary: Vocabulary) -> None:
        self.vocabulary = vocabulary
        self.vectors = {}  # type: Dict[int, Dict[int, float]]
        self.last_query_scored = 0
        self._arrays = {}  # type: Dict[int, Tuple[np.ndarray, np.ndarray]]  # words, weights
        self._row = {}  # type: Dict[int, int]  # keyframe id -> row of the table
        self._free = []  # type: List[int]
        self._ids = np.full(16, -1, dtype=np.int64)  # row -> keyframe id (-1: free)
        self._holds = np.zeros((16, len(vocabulary)), dtype=bool)  # row, word -> held

    def add(self, kf_id: int, bow: Dict[int, float]) -> None:
        if kf_id in self._row:
            self.erase(kf_id)
        self.vectors[kf_id] = bow
        words = np.fromiter(bow.keys(), dtype=np.int64, count=len(bow))
        self._arrays[kf_id] = (words, np.fromiter(bow.values(), dtype=np.float64,
                                                  count=len(bow)))
        if not self._free:
            n = len(self._ids)
            self._ids = np.r_[self._ids, np.full(n, -1, dtype=np.int64)]
            self._holds = np.r_[self._holds, np.zeros_like(self._holds)]
            self._free = list(range(2 * n - 1, n - 1, -1))
        row = self._free.pop()
        self._row[kf_id] = row
        self._ids[row] = kf_id
        self._holds[row, words] = True

    def erase(self, kf_id: int) -> None:
        self.vectors.pop(kf_id, None)
        self._arrays.pop(kf_id, None)
        row = self._row.pop(kf_id, None)
        if row is not None:
            self._holds[row] = False
            self._ids[row] = -1
            self._free.append(row)

    def __len__(self) -> int:
        return len(self.vectors)

    def score(self, bow: Dict[int, float], words: np.ndarray, weights: np.ndarray,
              kf_id: int) -> float:
        """``Vocabulary.score(bow, self.vectors[kf_id])`` to the last bit (the same terms,
        summed in the same order), on arrays: ``words`` and ``weights`` are ``bow``'s."""
        other_w, other_v = self._arrays[kf_id]
        a_w, a_v, b_w, b_v = words, weights, other_w, other_v
        if len(a_w) > len(b_w):
            a_w, a_v, b_w, b_v = b_w, b_v, a_w, a_v
        dense = np.zeros(len(self.vocabulary))
        held = np.zeros(len(self.vocabulary), dtype=bool)
        dense[b_w] = b_v
        held[b_w] = True
        shared = held[a_w]
        va, vb = a_v[shared], dense[a_w[shared]]
        if len(va) == 0:
            return 0.0
        terms = np.abs(va) + np.abs(vb) - np.abs(va - vb)
        return float(np.add.accumulate(terms)[-1]) / 2.0  # summed one by one, as the loop

    def query(self, bow: Dict[int, float], exclude: Iterable[int] = (), min_score: float = 0.0,
              max_results: int = 10) -> List[Tuple[int, float]]:
        """Keyframes sharing words with ``bow``, best first, as (kf_id, score)."""
        words = np.fromiter(bow.keys(), dtype=np.int64, count=len(bow))
        weights = np.fromiter(bow.values(), dtype=np.float64, count=len(bow))
        shared = np.count_nonzero(self._holds[:, words], axis=1)
        shared[self._ids < 0] = 0
        exclude = set(exclude)
        if exclude:
            for kf_id in exclude:
                row = self._row.get(kf_id)
                if row is not None:
                    shared[row] = 0
        if not shared.any():
            self.last_query_scored = 0
            return []
        # like DBoW2: only score keyframes with at least 80 % of the best word overlap
        best = int(shared.max())
        cand = self._ids[np.flatnonzero((shared > 0) & (shared >= 0.8 * best))].tolist()
        self.last_query_scored = len(cand)
        scored = [(k, self.score(bow, words, weights, k)) for k in cand]
        scored = [ks for ks in scored if ks[1] >= min_score]
        scored.sort(key=lambda ks: (-ks[1], ks[0]))
        return scored[:max_results]
