"""Scoring sequences continued from one network: which row teaches each object, and gain beside forgetting."""

from __future__ import annotations

import pytest

from learners.continual.scores import continual_summary, learned_rows, summary_table


def table(**scores: tuple[float, float]) -> dict:
    return {name: {"success_at": list(s), "n": 10} for name, s in scores.items()}


def test_an_object_is_learned_by_the_starting_network_or_the_first_task_that_trains_on_it():
    assert learned_rows(["bar", "h1", "h2"], ["bar", "cup"], [["h1"], ["h2", "h1"]]) == [0, 1, 2]
    with pytest.raises(ValueError, match="object 'h3': neither the starting network nor any task"):
        learned_rows(["bar", "h3"], ["bar"], [["h1"]])


def test_gain_is_what_an_objects_own_task_added_and_forgetting_what_the_later_ones_took():
    rows = [
        table(bar=(0.9, 1.0), h1=(0.2, 0.5), h2=(0.1, 0.4)),  # the starting network
        table(bar=(0.8, 0.9), h1=(0.7, 0.9), h2=(0.2, 0.5)),  # after task h1
        table(bar=(0.8, 0.8), h1=(0.6, 0.7), h2=(0.5, 0.9)),
    ]  # after task h2
    found = continual_summary(rows, ["bar", "h1", "h2"], [0, 1, 2], proposals=2)
    assert found["matrix"]["2"] == [[1.0, 0.5, 0.4], [0.9, 0.9, 0.5], [0.8, 0.7, 0.9]]
    at2 = found["metrics"]["2"]
    assert at2["learning_gain"] == pytest.approx({"h1": 0.4, "h2": 0.4})
    assert at2["forgetting"] == pytest.approx({"bar": 0.2, "h1": 0.2})
    assert at2["average_learning_gain"] == pytest.approx(0.4) and at2["max_forgetting"] == pytest.approx(0.2)
    assert found["metrics"]["1"]["learning_gain"] == pytest.approx({"h1": 0.5, "h2": 0.3})
    lines = summary_table({"proposals": 2, "runs": {"ewc": {"tasks": ["h1", "h2"], **found}}})
    assert lines[2].startswith("| ewc | 2 | +0.400 | 0.100 (0.10) | 0.633 | +0.400 | 0.200 (0.20) | 0.800 |")
