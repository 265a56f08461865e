"""Which person to go to first (docs/interfaces.md §3).

S_i = w_conf * C_i/max C + w_path * (1 - L_i/max L) + w_dist * (1 - d_i/max d), with the
maxima over the frame's detections (path lengths over the reachable ones) and 0/0 = 0.

The paper's text gives an unreachable person "P = 0 (maximum path penalty)", which would make
(1 - P) = 1 and *reward* it with the best path term. Here an unreachable person gets no path
credit: its w_path term is 0.
"""

from typing import List, Optional, Sequence


def _normalise(values: Sequence[float]) -> List[float]:
    top = max(values) if values else 0.0
    return [v / top if top > 0 else 0.0 for v in values]


def recommendation_scores(confidences: Sequence[float], path_lengths: Sequence[Optional[float]],
                          pixel_distances: Sequence[float], w_conf: float = 0.6,
                          w_path: float = 0.3, w_dist: float = 0.1) -> List[float]:
    """Score of each detection; ``path_lengths[i]`` is None when person i is unreachable."""
    if not len(confidences) == len(path_lengths) == len(pixel_distances):
        raise ValueError("confidences, path_lengths and pixel_distances differ in length")
    conf_norm = _normalise([float(c) for c in confidences])
    reachable = [float(p) for p in path_lengths if p is not None]
    top_path = max(reachable) if reachable else 0.0
    dist_norm = _normalise([float(d) for d in pixel_distances])
    scores = []
    for c_hat, length, d_hat in zip(conf_norm, path_lengths, dist_norm):
        if length is None:
            path_term = 0.0
        else:
            p_hat = float(length) / top_path if top_path > 0 else 0.0
            path_term = w_path * (1.0 - p_hat)
        scores.append(w_conf * c_hat + path_term + w_dist * (1.0 - d_hat))
    return scores


def rank_by_score(scores: Sequence[float], confidences: Sequence[float]) -> List[int]:
    """Detection indices best first: higher score, then higher confidence, then lower index."""
    return sorted(range(len(scores)), key=lambda i: (-scores[i], -confidences[i], i))
