"""The Williams design against its definition: position balance and neighbour balance."""

import itertools
from collections import Counter

import pytest
from hypothesis import given
from hypothesis import strategies as st

from study.errors import CounterbalanceError, StudyError
from study.protocol.counterbalance import first_row, order_for_slot, williams_square


@pytest.mark.parametrize("n", range(2, 7))
def test_every_row_is_an_order_of_all_conditions(n):
    rows = williams_square(n)
    assert len(rows) == (2 * n if n % 2 else n)
    assert all(sorted(row) == list(range(n)) for row in rows)


@pytest.mark.parametrize("n", range(2, 7))
def test_every_condition_appears_equally_often_in_each_position(n):
    rows = williams_square(n)
    for position in range(n):
        counts = Counter(row[position] for row in rows)
        assert set(counts) == set(range(n))
        assert len(set(counts.values())) == 1


@pytest.mark.parametrize("n", range(2, 7))
def test_every_ordered_pair_of_neighbours_appears_equally_often(n):
    rows = williams_square(n)
    pairs = Counter(pair for row in rows for pair in itertools.pairwise(row))
    assert set(pairs) == set(itertools.permutations(range(n), 2))
    assert len(set(pairs.values())) == 1


def test_the_first_row_alternates_from_both_ends():
    assert first_row(6) == (0, 1, 5, 2, 4, 3)
    assert first_row(5) == (0, 1, 4, 2, 3)


def test_three_conditions_give_the_references_six_orders_in_its_order():
    assert sorted(williams_square(3)) == sorted(itertools.permutations(range(3)))
    orders = ["".join(order_for_slot(["A", "B", "C"], slot)) for slot in range(6)]
    assert orders == ["ABC", "BCA", "CAB", "CBA", "ACB", "BAC"]


def test_four_conditions_give_the_square_built_by_hand():
    # first row 0, 1, n-1, 2 = 0, 1, 3, 2; row r adds r mod 4; n even: no reversed rows
    assert williams_square(4) == [(0, 1, 3, 2), (1, 2, 0, 3), (2, 3, 1, 0), (3, 0, 2, 1)]


def test_one_condition_has_one_order():
    assert set(williams_square(1)) == {(0,)}
    assert order_for_slot(["png"], 7) == ["png"]


@pytest.mark.parametrize("n", range(1, 9))
def test_the_first_slots_take_each_row_once_in_turn(n):
    conditions = [f"system-{i}" for i in range(n)]
    rows = williams_square(n)
    assert [order_for_slot(conditions, slot) for slot in range(len(rows))] == [
        [conditions[i] for i in row] for row in rows
    ]


@given(slot=st.integers(min_value=0, max_value=10**6), n=st.integers(min_value=1, max_value=8))
def test_the_orders_repeat_after_one_cycle_of_rows(slot, n):
    conditions = [f"system-{i}" for i in range(n)]
    cycle = 2 * n if n % 2 else n
    assert order_for_slot(conditions, slot + cycle) == order_for_slot(conditions, slot)


@given(start=st.integers(min_value=0, max_value=10**6), n=st.integers(min_value=2, max_value=6))
def test_any_full_run_of_consecutive_slots_is_balanced(start, n):
    conditions = [str(i) for i in range(n)]
    width = len(williams_square(n))
    orders = [order_for_slot(conditions, slot) for slot in range(start, start + width)]
    for position in range(n):
        assert Counter(order[position] for order in orders) == Counter({c: width // n for c in conditions})


@pytest.mark.parametrize("n", [0, -1, 2.0, True, "3"])
def test_a_square_needs_a_whole_positive_size(n):
    with pytest.raises(CounterbalanceError, match="whole number"):
        williams_square(n)


@pytest.mark.parametrize("slot", [-1, 1.0, True, "2", None])
def test_a_slot_is_a_whole_number_from_zero(slot):
    with pytest.raises(StudyError, match="slot"):
        order_for_slot(["png", "cartesian"], slot)


@pytest.mark.parametrize("conditions", [[], ["png", "png"], "png"])
def test_conditions_must_be_distinct_names(conditions):
    with pytest.raises(CounterbalanceError, match="distinct"):
        order_for_slot(conditions, 0)
