"""The activation equation, checked against sums worked by hand, and its properties."""

from __future__ import annotations

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from distarch import (
    Counter,
    CounterSpec,
    InvalidRequestError,
    UnknownVariableError,
    Vocabulary,
    compute_activation,
    maxima_of,
    merge_maxima,
)
from distarch.activation import (
    activation_level,
    level_of,
    validate_counters,
    validate_distances,
)


def test_two_behaviors_three_variables_and_a_denial_counter() -> None:
    # A: d=2, yaw=0.5, time=10, denied 3 times; B: d=4, yaw=1.0, time=5, never denied.
    a = {"distance_m": 2.0, "yaw_rad": 0.5, "time_to_start_s": 10.0}
    b = {"distance_m": 4.0, "yaw_rad": 1.0, "time_to_start_s": 5.0}
    maxima = maxima_of([a, b])
    assert maxima == {"distance_m": 4.0, "yaw_rad": 1.0, "time_to_start_s": 10.0}
    # A: ratios 0.5, 0.5, 1.0 -> F = 3 - 2 = 1; Y = 3/100; (1 + 0.03) / (3 + 1)
    act_a = compute_activation(a, {"denial": Counter(3)}, maxima)
    assert act_a.ratios == {"distance_m": 0.5, "time_to_start_s": 1.0, "yaw_rad": 0.5}
    assert act_a.f == pytest.approx(1.0)
    assert act_a.y == pytest.approx(0.03)
    assert act_a.activation == pytest.approx(1.03 / 4)
    # B: ratios 1, 1, 0.5 -> F = 0.5; Y = 0; 0.5 / 4
    act_b = compute_activation(b, {"denial": Counter(0)}, maxima)
    assert act_b.activation == pytest.approx(0.125)


def test_a_variable_at_minus_one_is_dropped() -> None:
    a = {"distance_m": 2.0, "yaw_rad": -1.0}
    b = {"distance_m": 4.0, "yaw_rad": 1.0}
    maxima = maxima_of([a, b])
    act = compute_activation(a, {}, maxima)
    # Only distance counts: Np = 1, F = 1 - 2/4.
    assert act.np == 1
    assert act.ratios == {"distance_m": 0.5}
    assert act.activation == pytest.approx(0.5)
    # B: F = 2 - (1 + 1) = 0.
    assert compute_activation(b, {}, maxima).activation == 0.0


def test_a_type_only_ever_at_minus_one_has_no_maximum() -> None:
    assert maxima_of([{"yaw_rad": -1.0}, {"yaw_rad": -1.0, "distance_m": 1.0}]) == {
        "distance_m": 1.0
    }


def test_all_maxima_zero_gives_ratio_zero() -> None:
    maxima = maxima_of([{"distance_m": 0.0}, {"distance_m": 0.0}])
    assert maxima == {"distance_m": 0.0}
    act = compute_activation({"distance_m": 0.0}, {}, maxima)
    assert act.ratios == {"distance_m": 0.0}
    assert act.activation == 1.0


def test_one_challenger_is_its_own_maximum() -> None:
    d = {"distance_m": 3.0, "yaw_rad": 0.2}
    act = compute_activation(d, {"denial": Counter(0)}, maxima_of([d]))
    assert act.activation == 0.0  # every ratio is 1, the counter adds nothing


def test_a_saturated_counter_weighs_one() -> None:
    assert Counter(99).term == pytest.approx(0.99)
    assert Counter(100).term == 1.0
    assert Counter(5000).term == 1.0
    d = {"distance_m": 3.0}
    act = compute_activation(d, {"denial": Counter(250)}, maxima_of([d]))
    assert act.activation == pytest.approx((0 + 1.0) / 2)


def test_no_variables_and_no_counters_is_zero() -> None:
    assert compute_activation({}, {}, {}).activation == 0.0
    assert compute_activation({"distance_m": -1.0}, {}, {}).activation == 0.0


def test_counter_scale_settings() -> None:
    c = Counter(7, scalar=10, res=10)
    assert c.term == pytest.approx(0.7)
    assert CounterSpec(scalar=1000, res=50).at(60).term == 1.0
    with pytest.raises(InvalidRequestError, match="res .* must not exceed scalar"):
        CounterSpec(scalar=10, res=100)
    with pytest.raises(InvalidRequestError, match="scalar must be > 0"):
        CounterSpec(scalar=0)


@pytest.mark.parametrize("bad", [-0.5, -2.0, math.nan, math.inf, -math.inf])
def test_bad_distances_name_the_behavior_and_value(bad: float) -> None:
    with pytest.raises(InvalidRequestError) as e:
        validate_distances("go_to_red", {"distance_m": bad})
    assert "go_to_red" in str(e.value)
    assert "distance_m" in str(e.value)
    assert repr(bad) in str(e.value)


def test_distance_must_be_a_number() -> None:
    with pytest.raises(InvalidRequestError, match="must be a number"):
        validate_distances("b", {"distance_m": "far"})  # type: ignore[dict-item]


def test_unknown_variable_type_against_the_vocabulary() -> None:
    with pytest.raises(UnknownVariableError, match="'distance'.*known types are"):
        validate_distances("go_to_red", {"distance": 1.0}, Vocabulary.standard())
    voc = Vocabulary.standard().extended(["battery_pct"])
    assert validate_distances("b", {"battery_pct": 5}, voc) == {"battery_pct": 5.0}
    assert validate_distances("b", {"whatever": 1.0}, Vocabulary(open=True)) == {"whatever": 1.0}


def test_bad_counters() -> None:
    with pytest.raises(InvalidRequestError, match="counts are integers >= 0"):
        validate_counters("b", {"tries": Counter(-1)})
    with pytest.raises(InvalidRequestError, match="counts are integers"):
        validate_counters("b", {"tries": Counter(1.5)})  # type: ignore[arg-type]
    with pytest.raises(InvalidRequestError, match="must be a distarch.Counter"):
        validate_counters("b", {"tries": 3})  # type: ignore[dict-item]


# -- properties -------------------------------------------------------------------------

VARS = ["distance_m", "yaw_rad", "time_to_start_s"]
# Subnormal floats underflow to 0 when scaled; real distances are far from them.
distance = st.one_of(st.just(-1.0), st.just(0.0), st.floats(1e-6, 1e6))
distances = st.dictionaries(st.sampled_from(VARS), distance)
counters = st.dictionaries(
    st.sampled_from(["denial", "tries"]),
    st.builds(Counter, st.integers(0, 500)),
)


@given(st.lists(st.tuples(distances, counters), min_size=1, max_size=6))
def test_activation_is_always_in_0_1(
    reqs: list[tuple[dict[str, float], dict[str, Counter]]],
) -> None:
    maxima = maxima_of(d for d, _ in reqs)
    for d, c in reqs:
        assert 0.0 <= compute_activation(d, c, maxima).activation <= 1.0


@given(
    st.lists(distances, min_size=1, max_size=5),
    st.sampled_from(VARS),
    st.floats(0, 1, allow_nan=False),
)
def test_lowering_own_distance_never_lowers_activation(
    others: list[dict[str, float]], var: str, factor: float
) -> None:
    mine = {v: 10.0 for v in VARS}
    before = compute_activation(mine, {}, maxima_of([mine, *others])).activation
    lowered = dict(mine, **{var: mine[var] * factor})
    after = compute_activation(lowered, {}, maxima_of([lowered, *others])).activation
    assert after >= before - 1e-12


@given(
    st.lists(distances, min_size=1, max_size=5),
    st.sampled_from(VARS),
    st.floats(1e-3, 1e3, allow_nan=False),
)
def test_scaling_one_variable_type_changes_no_activation(
    reqs: list[dict[str, float]], var: str, k: float
) -> None:
    scaled = [{n: (v * k if n == var and v >= 0 else v) for n, v in d.items()} for d in reqs]
    m1, m2 = maxima_of(reqs), maxima_of(scaled)
    for d, s in zip(reqs, scaled, strict=True):
        a = compute_activation(d, {}, m1).activation
        b = compute_activation(s, {}, m2).activation
        assert b == pytest.approx(a, abs=1e-9)


def test_merge_maxima_takes_the_maximum_per_type() -> None:
    assert merge_maxima([{"a_m": 1.0, "b": 5.0}, {"a_m": 3.0}, {}]) == {"a_m": 3.0, "b": 5.0}


@given(st.lists(st.tuples(distances, counters), min_size=1, max_size=6), st.booleans())
def test_the_hot_path_level_is_the_equation_to_the_last_bit(
    reqs: list[tuple[dict[str, float], dict[str, Counter]]], partial_maxima: bool
) -> None:
    """activation_level and level_of (the auction's) equal compute_activation exactly,
    also with a maximum missing (taken as the request's own value)."""
    maxima = maxima_of(d for d, _ in reqs[1:] if partial_maxima) or maxima_of(d for d, _ in reqs)
    for d, c in reqs:
        want = compute_activation(d, c, maxima).activation
        assert activation_level(d, c, maxima) == want
        y = math.fsum(x.term for x in c.values())
        assert level_of(d, maxima, y, len(c)) == want
