import pytest
from hypothesis import given, strategies as st

from rescue_vslam.planning.recommendation import rank_by_score, recommendation_scores


def test_one_person_gets_full_conf_and_no_path_or_distance_penalty():
    # C/maxC = 1, P = L/maxL = 1 -> (1-P) = 0, D = 1 -> (1-D) = 0
    assert recommendation_scores([0.4], [12.0], [300.0]) == [pytest.approx(0.6)]


def test_formula_by_hand():
    s = recommendation_scores([0.9, 0.45], [10.0, 5.0], [100.0, 400.0])
    assert s[0] == pytest.approx(0.6 * 1.0 + 0.3 * (1 - 1.0) + 0.1 * (1 - 0.25))
    assert s[1] == pytest.approx(0.6 * 0.5 + 0.3 * (1 - 0.5) + 0.1 * (1 - 1.0))


def test_unreachable_gets_no_path_credit():
    s = recommendation_scores([0.8, 0.8], [None, 10.0], [100.0, 100.0])
    # reachable one: P = 1 (the only reachable length), so its path term is 0 too; both equal
    assert s[0] == pytest.approx(s[1])
    s = recommendation_scores([0.8, 0.8, 0.8], [None, 10.0, 20.0], [100.0, 100.0, 100.0])
    assert s[1] > s[2] > s[0] - 1e-12
    assert s[0] == pytest.approx(0.6)       # no path credit, (1 - D) = 0


def test_all_unreachable():
    s = recommendation_scores([0.5, 1.0], [None, None], [10.0, 20.0])
    assert s == [pytest.approx(0.6 * 0.5 + 0.1 * 0.5), pytest.approx(0.6)]


def test_person_at_start_has_zero_path_and_distance():
    s = recommendation_scores([0.5, 0.5], [0.0, 8.0], [0.0, 50.0])
    assert s[0] == pytest.approx(0.6 + 0.3 + 0.1)
    assert s[1] == pytest.approx(0.6)
    # 0/0 = 0: everyone at the start
    assert recommendation_scores([0.5], [0.0], [0.0]) == [pytest.approx(1.0)]


def test_ties_go_to_higher_confidence_then_index():
    assert rank_by_score([0.7, 0.7, 0.9], [0.3, 0.6, 0.1]) == [2, 1, 0]
    assert rank_by_score([0.5, 0.5], [0.4, 0.4]) == [0, 1]
    assert rank_by_score([], []) == []


def test_weights_apply():
    s = recommendation_scores([1.0, 0.5], [1.0, 2.0], [1.0, 2.0], w_conf=0, w_path=1, w_dist=0)
    assert s == [pytest.approx(0.5), pytest.approx(0.0)]


def test_length_mismatch():
    with pytest.raises(ValueError):
        recommendation_scores([1.0], [], [1.0])


@given(st.lists(st.tuples(st.floats(0.25, 1), st.one_of(st.none(), st.floats(0, 60)),
                          st.floats(0, 1000)), min_size=1, max_size=8))
def test_scores_bounded_and_ranking_is_a_permutation(people):
    conf, length, dist = zip(*people)
    s = recommendation_scores(conf, length, dist)
    assert all(-1e-12 <= v <= 1.0 + 1e-12 for v in s)
    order = rank_by_score(s, conf)
    assert sorted(order) == list(range(len(people)))
    assert all(s[a] >= s[b] for a, b in zip(order, order[1:]))
