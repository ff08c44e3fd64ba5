"""The success rules and the explosion test, on plain tensors (no env)."""

from types import SimpleNamespace

import torch

from crossdex.envs.termination import SuccessCounter, exploded


def steps(counter: SuccessCounter, lifts: list[list[bool]], near: list[bool]) -> list[tuple]:
    near_t = torch.tensor(near)
    return [counter.update(torch.tensor(lift), near_t) for lift in lifts]


def test_consecutive_needs_the_steps_in_a_row_and_cumulative_any_steps():
    lifts = [[True, True], [False, True], [True, True]]
    rows = steps(SuccessCounter("consecutive", 2, 2, "cpu"), lifts, [True, True])
    assert [r[0].tolist() for r in rows] == [[False, False], [False, True], [False, True]]
    assert all(r[2] is None and not r[1].any() for r in rows)  # no hold, never over unsuccessfully
    rows = steps(SuccessCounter("cumulative", 2, 2, "cpu"), lifts, [True, True])
    assert [r[0].tolist() for r in rows] == [[False, False], [False, True], [True, True]]


def test_forced_lift_holds_from_the_first_lift_and_judges_the_hand_at_its_end():
    counter = SuccessCounter("forced_lift", 2, 2, "cpu")
    first = counter.update(torch.tensor([True, False]), torch.tensor([True, True]))
    assert first[2].tolist() == [True, False] and counter.holding.tolist() == [True, False]
    # a hold goes on whatever the object does; the second env starts its hold a step later
    rows = steps(counter, [[False, True], [False, False], [False, False]], [True, False])
    assert [r[2].tolist() for r in rows] == [[False, True], [False, False], [False, False]]
    success, over = [r[0].tolist() for r in rows], [r[1].tolist() for r in rows]
    assert success == [[False, False], [True, False], [True, False]]  # env 0: 2 frozen steps, hand near
    assert over == [[False, False], [False, False], [False, True]]  # env 1: its hold ended with the hand away
    counter.clear(torch.tensor([True, False]))
    assert counter.lift_count.tolist()[0] == 0 and counter.holding.tolist() == [False, True]


def test_a_fast_or_non_finite_world_has_exploded():
    qvel = torch.tensor([[0.0, 1.0], [0.0, 101.0], [float("nan"), 0.0], [0.0, 0.0]])
    qpos = torch.tensor([[0.0], [0.0], [0.0], [float("inf")]])
    group = SimpleNamespace(qvel=qvel, qpos=qpos)
    assert exploded([group], 100.0).tolist() == [False, True, True, True]
