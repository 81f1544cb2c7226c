"""Tests of the argument checks (grasp_env.validate): what each accepts, what it returns, and the one message shape
``<name>: expected <what>, got <value>``."""

from __future__ import annotations

import math

import numpy as np
import pytest

from grasp_env.errors import UserError
from grasp_env.validate import check_choice, check_float, check_int, check_positive, message


def test_the_message_names_the_value_what_was_expected_and_what_it_got():
    assert message("workers", "an int >= 0", -1) == "workers: expected an int >= 0, got -1"
    assert message("robot", "one of ['a']", "b") == "robot: expected one of ['a'], got 'b'"


def test_check_int_returns_an_int_and_takes_numpy_integers():
    assert check_int("n", 3, 1) == 3
    value = check_int("n", np.int64(7), 0, 10)
    assert value == 7 and type(value) is int


@pytest.mark.parametrize(
    "value, minimum, maximum, text",
    [
        (0, 1, None, "n: expected an int >= 1, got 0"),
        (11, 0, 10, r"n: expected an int in \[0, 10\], got 11"),
        (6, None, 5, "n: expected an int <= 5, got 6"),
        (True, 0, None, "n: expected an int >= 0, got True"),
        (np.bool_(True), 0, None, "n: expected an int >= 0, got"),
        (2.0, 0, None, "n: expected an int >= 0, got 2.0"),
        ("3", 0, None, "n: expected an int >= 0, got '3'"),
    ],
)
def test_check_int_refuses_what_is_no_int_in_range(value, minimum, maximum, text):
    with pytest.raises(ValueError, match=f"^{text}"):
        check_int("n", value, minimum, maximum)


def test_checks_raise_the_class_asked_for_and_a_type_error_for_the_wrong_type_when_asked():
    with pytest.raises(UserError, match=r"^--scenes: expected an int >= 1, got 0$"):
        check_int("--scenes", 0, 1, error=UserError)
    with pytest.raises(TypeError, match=r"n: expected an int >= 1 \(scenes\), got 1.5"):
        check_int("n", 1.5, 1, note="scenes", type_error=TypeError)
    with pytest.raises(ValueError):
        check_int("n", 0, 1, type_error=TypeError)  # in the wrong range, not of the wrong type


def test_check_float_bounds_and_finiteness():
    assert check_float("x", 1, 0, 1) == 1.0 and type(check_float("x", np.float32(0.5))) is float
    for value in (math.nan, math.inf, -math.inf):
        with pytest.raises(ValueError, match="x: expected a finite number, got"):
            check_float("x", value)
    with pytest.raises(ValueError, match=r"^x: expected a finite number in \[0, 1\) \(a fraction\), got 1$"):
        check_float("x", 1, 0, 1, exclusive_maximum=True, note="a fraction")
    with pytest.raises(ValueError, match=r"^x: expected a finite number in \(0, 180\), got 0$"):
        check_float("x", 0, 0, 180, exclusive_minimum=True, exclusive_maximum=True)
    with pytest.raises(TypeError, match=r"^x: expected a finite number >= 0 \(m\), got '0.1'$"):
        check_float("x", "0.1", 0, note="m", type_error=TypeError)
    with pytest.raises(ValueError, match="got True"):
        check_float("x", True)


def test_check_positive():
    assert check_positive("mass", 0.2) == 0.2
    for value in (0, -1.0, math.inf, None):
        with pytest.raises(ValueError, match="^mass: expected a finite number > 0, got"):
            check_positive("mass", value)


def test_check_choice():
    assert check_choice("layout", "pile", ("single", "pile")) == "pile"
    assert check_choice("render_mode", None, ["rgb_array"], optional=True) is None
    with pytest.raises(ValueError, match=r"^layout: expected one of \['single', 'pile'\], got 'heap'$"):
        check_choice("layout", "heap", ("single", "pile"))
    with pytest.raises(ValueError, match=r"^render_mode: expected None or one of \['rgb_array'\], got 'video'$"):
        check_choice("render_mode", "video", ["rgb_array"], optional=True)
    with pytest.raises(TypeError, match=r"^robot: expected one of \['ur10'\] \(a string\), got \['ur10'\]$"):
        check_choice("robot", ["ur10"], ["ur10"], type_error=TypeError)
    with pytest.raises(ValueError, match="got None"):
        check_choice("robot", None, ["ur10"])
    with pytest.raises(ValueError, match=r"got \['ur10'\]"):
        check_choice("robot", ["ur10"], {"ur10"})  # an unhashable value among a set of choices
