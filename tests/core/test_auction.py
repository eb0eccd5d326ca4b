"""The auction house of one mutex: award, ties, denial counters, order independence."""

from __future__ import annotations

import pytest
from hypothesis import given
from hypothesis import strategies as st

from distarch import (
    DENIAL,
    CounterSpec,
    InvalidRequestError,
    MutexAuction,
    Reason,
    Request,
    maxima_of,
)


def req(b: str, d: float, *, pos: int = 0, denial: bool = True, cycle_joined: int = 0) -> Request:
    return Request(
        behavior=b,
        mutex="motor",
        distances={"distance_m": d},
        rank=(cycle_joined, pos, b),
        denial=CounterSpec() if denial else None,
    )


def run(auction: MutexAuction, cycle: int, *reqs: Request, custom: dict[str, float] | None = None):
    return auction.run(cycle, reqs, maxima_of(r.distances for r in reqs), custom)


def test_the_closer_behavior_wins_and_the_loser_counts_denials() -> None:
    a = MutexAuction("motor")
    r = run(a, 0, req("red", 8.0, pos=0), req("blue", 4.0, pos=1))
    assert r.winner == "blue"
    assert r.reason is Reason.HIGHEST
    assert r.activations == {"red": 0.0, "blue": pytest.approx(0.25)}
    # Cycle 1: red's denial counter is 1 -> (0 + 0.01) / 2
    r = run(a, 1, req("red", 8.0, pos=0), req("blue", 4.0, pos=1))
    assert r.bid("red").counters[DENIAL].count == 1
    assert r.bid("red").activation == pytest.approx(0.005)
    assert a.denial_count("red") == 2
    assert a.denial_count("blue") == 0


def test_denial_counter_resets_on_award_and_when_the_request_stops() -> None:
    a = MutexAuction("motor")
    for c in range(3):
        run(a, c, req("red", 8.0), req("blue", 4.0, pos=1))
    assert a.denial_count("red") == 3
    run(a, 3, req("blue", 4.0, pos=1))  # red stops requesting
    assert a.denial_count("red") == 0
    r = run(a, 4, req("red", 8.0), req("blue", 4.0, pos=1))
    assert r.bid("red").counters[DENIAL].count == 0
    # Red alone wins -> its counter resets.
    run(a, 5, req("red", 8.0))
    assert a.denial_count("red") == 0


def test_a_behavior_denied_long_enough_gets_the_full_counter_weight() -> None:
    a = MutexAuction("motor")
    # near has no denial counter: 1 - 1/10 = 0.9 every cycle; far's best is 0.5.
    for c in range(150):
        r = run(a, c, req("far", 10.0), req("near", 1.0, pos=1, denial=False))
        assert r.winner == "near"
    bid = r.bid("far")
    assert bid.counters[DENIAL].count == 149
    assert bid.counter_terms[DENIAL] == 1.0
    # far: F = 0, Y = 1 (saturated at res = 100) -> (0 + 1) / 2.
    assert bid.activation == 0.5


def test_the_denial_counter_ends_a_long_wait() -> None:
    # Both count denials. far = (0 + c/100) / 2 grows while near = 0.9 / 2 = 0.45;
    # At its 90th denial far ties with near exactly (0.9/2 both), and the tie goes to
    # deployment order (both have requested since cycle 0): far comes first.
    a = MutexAuction("motor")
    results = [run(a, c, req("far", 10.0), req("near", 1.0, pos=1)) for c in range(100)]
    winners = [r.winner for r in results]
    assert winners.index("far") == 90
    assert set(winners[:90]) == {"near"}
    assert results[90].activations["far"] == results[90].activations["near"]
    assert results[90].reason is Reason.DEPLOYMENT_ORDER


def test_tie_goes_to_the_earliest_unbroken_run() -> None:
    a = MutexAuction("motor")
    run(a, 0, req("b", 2.0, pos=1, denial=False))
    r = run(a, 1, req("a", 2.0, pos=0, denial=False), req("b", 2.0, pos=1, denial=False))
    assert r.activations["a"] == r.activations["b"]
    assert r.winner == "b"  # b has requested since cycle 0, a since cycle 1
    assert r.reason is Reason.EARLIEST_RUN


def test_tie_on_run_start_goes_to_deployment_order() -> None:
    a = MutexAuction("motor")
    r = run(a, 0, req("b", 2.0, pos=1, denial=False), req("a", 2.0, pos=5, denial=False))
    assert r.winner == "b"
    assert r.reason is Reason.DEPLOYMENT_ORDER


def test_a_broken_run_starts_again() -> None:
    a = MutexAuction("motor")
    run(a, 0, req("a", 2.0, pos=1, denial=False))
    run(a, 1, req("b", 2.0, pos=0, denial=False))  # a stops: its run ends
    r = run(a, 2, req("a", 2.0, pos=1, denial=False), req("b", 2.0, pos=0, denial=False))
    assert r.bid("a").run_start == 2
    assert r.bid("b").run_start == 1
    assert r.winner == "b"


def test_no_requests_no_winner() -> None:
    r = MutexAuction("motor").run(0, [], {})
    assert r.winner is None
    assert r.reason is Reason.NO_REQUESTS
    assert "no winner" in r.explain()


def test_custom_activation_is_used_and_checked() -> None:
    a = MutexAuction("motor")
    r1 = Request("a", "motor", {"distance_m": 1.0}, rank=(0, 0, "a"), custom_activation=True)
    r2 = Request("b", "motor", {"distance_m": 5.0}, rank=(0, 1, "b"))
    res = a.run(0, [r1, r2], maxima_of([r1.distances, r2.distances]), {"a": 0.1})
    assert res.bid("a").activation == 0.1 and res.bid("a").custom
    # b is the maximum of its only variable: 1 - 5/5 = 0; a's custom 0.1 beats it.
    assert res.bid("b").activation == 0.0
    assert res.winner == "a"


def test_requests_of_the_wrong_mutex_or_twice_are_refused() -> None:
    a = MutexAuction("motor")
    with pytest.raises(InvalidRequestError, match="sent to mutex 'motor'"):
        a.decide(0, [Request("x", "camera", {})], {})
    with pytest.raises(InvalidRequestError, match="twice"):
        a.decide(0, [req("x", 1.0), req("x", 2.0)], {"distance_m": 2.0})
    with pytest.raises(InvalidRequestError, match=r"in \[0, 1\]"):
        r = Request("x", "motor", {}, custom_activation=True)
        a.decide(0, [r], {}, {"x": 1.5})


def test_cycles_must_increase() -> None:
    a = MutexAuction("motor")
    run(a, 3, req("x", 1.0))
    with pytest.raises(ValueError, match="not after"):
        run(a, 3, req("x", 1.0))


def test_explain_names_terms_winner_and_rule() -> None:
    a = MutexAuction("motor")
    text = run(a, 0, req("red", 8.0), req("blue", 4.0, pos=1)).explain()
    assert "distance_m = 4 / max 8 -> ratio 0.500000" in text
    assert "winner: blue (highest activation)" in text
    assert "counter denial = 0" in text


# -- properties -------------------------------------------------------------------------

bids = st.lists(
    st.tuples(st.floats(0, 100, allow_nan=False), st.integers(0, 3)), min_size=1, max_size=7
)


@given(bids, st.randoms(use_true_random=False))
def test_the_award_does_not_depend_on_arrival_order(spec: list[tuple[float, int]], rnd) -> None:
    reqs = [req(f"b{i}", d, pos=p) for i, (d, p) in enumerate(spec)]
    shuffled = list(reqs)
    rnd.shuffle(shuffled)
    r1 = run(MutexAuction("motor"), 0, *reqs)
    r2 = run(MutexAuction("motor"), 0, *shuffled)
    assert r1 == r2


@given(st.lists(st.sampled_from([1.0, 2.0, 3.0]), min_size=2, max_size=6))
def test_ties_follow_the_rule(ds: list[float]) -> None:
    # Behaviors join one per cycle (b0 first); equal distances tie on activation.
    a = MutexAuction("motor")
    reqs: list[Request] = []
    result = None
    for c, d in enumerate(ds):
        reqs.append(req(f"b{c}", d, pos=len(ds) - c, denial=False))
        result = run(a, c, *reqs)
    assert result is not None
    top = max(b.activation for b in result.bids)
    tied = [b for b in result.bids if b.activation == top]
    expected = min(tied, key=lambda b: (b.run_start, b.rank))
    assert result.winner == expected.behavior
    if len(tied) > 1:
        assert result.reason in (Reason.EARLIEST_RUN, Reason.DEPLOYMENT_ORDER)


def test_a_deriving_bid_is_the_bid_built_with_keywords() -> None:
    from distarch.activation import Counter as C
    from distarch.auction import Bid

    args = ("go", {"distance_m": 1.0, "yaw_rad": 0.5}, {"denial": C(3, 100.0, 100.0)})
    maxima = {"distance_m": 4.0, "yaw_rad": 0.5}
    fast = Bid.deriving(*args, 0.5, False, 7, (0, 1, "go"), maxima)
    slow = Bid(*args, activation=0.5, custom=False, run_start=7, rank=(0, 1, "go"), maxima=maxima)
    assert fast == slow
    assert fast.ratios == {"distance_m": 0.25, "yaw_rad": 1.0}  # V / M, eq. (1)
    assert fast.counter_terms == {"denial": 0.03}  # count / scalar, eq. (5)
