"""The one parameter checker and the strict TOML tables: every bound at its edge, NaN and
infinity, the interval text, one-line errors naming the owner and the key."""

from __future__ import annotations

import math

import pytest

from kernel.errors import ConfigError
from kernel.params import check_integer, check_keys, check_number, interval, with_source
from kernel.tables import Table


@pytest.mark.parametrize(
    ("bounds", "text"),
    [
        ({}, "(-inf, inf)"),
        ({"at_least": 0.0}, "[0, inf)"),
        ({"above": 0.0}, "(0, inf)"),
        ({"at_most": 5.0}, "(-inf, 5]"),
        ({"below": 5.0}, "(-inf, 5)"),
        ({"at_least": 0.0, "at_most": 0.5}, "[0, 0.5]"),
        ({"above": 0.0, "below": 1250.0}, "(0, 1250)"),
        ({"above": 0.0, "infinite": True}, "(0, inf]"),
        ({"infinite": True}, "[-inf, inf]"),
    ],
)
def test_the_interval_says_which_ends_are_in(bounds: dict[str, float], text: str) -> None:
    assert interval(**bounds) == text  # type: ignore[arg-type]


def test_both_names_of_one_end_are_refused() -> None:
    with pytest.raises(ValueError):
        interval(at_least=0.0, above=0.0)
    with pytest.raises(ValueError):
        interval(at_most=1.0, below=1.0)


@pytest.mark.parametrize(
    ("bounds", "inside", "outside"),
    [
        ({"at_least": 1.0}, [1.0, 2.0], [0.999]),
        ({"above": 1.0}, [1.0000001, 3.0], [1.0, 0.0]),
        ({"at_most": 1.0}, [1.0, -5.0], [1.0000001]),
        ({"below": 1.0}, [0.9999999], [1.0, 2.0]),
        ({"at_least": 0.0, "at_most": 0.5}, [0.0, 0.5, 0.25], [-1e-12, 0.5000001]),
    ],
)
def test_every_bound_at_its_edge(
    bounds: dict[str, float], inside: list[float], outside: list[float]
) -> None:
    for value in inside:
        assert check_number("Owner", "key", value, "m", **bounds) == value  # type: ignore[arg-type]
    for value in outside:
        with pytest.raises(ConfigError) as info:
            check_number("Owner", "key", value, "m", **bounds)  # type: ignore[arg-type]
        assert str(info.value) == (
            f"Owner: 'key': a number in {interval(**bounds)} m, got {value!r}"  # type: ignore[arg-type]
        )


def test_nan_never_passes_and_infinity_only_when_allowed() -> None:
    with pytest.raises(ConfigError, match=r"a number in \[-inf, inf\], got nan"):
        check_number("O", "k", math.nan, allow_inf=True)
    with pytest.raises(ConfigError, match=r"\(0, inf\) N, got inf"):
        check_number("O", "k", math.inf, "N", above=0.0)
    assert check_number("O", "k", math.inf, "N", above=0.0, allow_inf=True) == math.inf
    with pytest.raises(ConfigError, match=r"\(0, inf\] N, got -inf"):
        check_number("O", "k", -math.inf, "N", above=0.0, allow_inf=True)


@pytest.mark.parametrize("value", [True, "1.0", None, [1.0]])
def test_only_real_numbers_are_numbers(value: object) -> None:
    with pytest.raises(ConfigError, match="'k': a number in"):
        check_number("O", "k", value)


def test_integers_admit_integral_floats_and_their_bounds() -> None:
    assert check_integer("O", "n", 3) == 3 and check_integer("O", "n", 2.0) == 2
    assert check_integer("O", "n", 1, at_least=1) == 1
    assert check_integer("O", "n", 2**70, at_least=0) == 2**70  # no float on the way
    for bad in (2.5, True, math.inf, 0, "3"):
        with pytest.raises(ConfigError, match=r"'n': an integer in \[1, 9\], got"):
            check_integer("O", "n", bad, at_least=1, at_most=9)


def test_keys_are_checked_against_the_allowed_ones_and_errors_change_owner() -> None:
    check_keys("f.toml", "pd", {"kp": 1}, required=["kp"], optional=["kd"])
    with pytest.raises(ConfigError, match=r"f\.toml: 'kq': not a parameter of 'pd'; expected one"):
        check_keys("f.toml", "pd", {"kq": 1}, required=[], optional=["kd", "kp"])
    with pytest.raises(ConfigError, match=r"f\.toml: 'kp': required for 'pd'"):
        check_keys("f.toml", "pd", {}, required=["kp"])
    err = ConfigError("PD", "kp", "a number in (0, inf) N/m, got -1")
    assert str(with_source(err, "f.toml")) == "f.toml: 'kp': a number in (0, inf) N/m, got -1"


def test_tables_check_through_the_same_rules_and_name_the_dotted_key() -> None:
    data = {"motor": {"mass": 2.0, "count": 4, "fractions": [0.5, 0.5], "spare": 1}}
    root = Table(data, "p.toml")
    motor = root.table("motor")
    assert motor is not None
    assert motor.number("mass", above=0.0, unit="kg") == 2.0
    assert motor.integer("count", at_least=1) == 4
    assert motor.numbers("fractions", length=2, above=0.0) == (0.5, 0.5)
    with pytest.raises(ConfigError, match=r"p.toml: 'motor.spare': unknown key"):
        motor.finish()
    with pytest.raises(ConfigError, match=r"p.toml: 'motor.mass': a number in \(2, inf\) kg"):
        Table(data["motor"], "p.toml", "motor").number("mass", above=2.0, unit="kg")
    bad = Table({"xs": [1.0, -1.0]}, "p.toml")
    with pytest.raises(ConfigError, match=r"'xs\[1\]': a number in \(0, inf\), got -1.0"):
        bad.numbers("xs", above=0.0)
    with pytest.raises(ConfigError, match=r"'missing': missing \(required\)"):
        Table({}, "p.toml").number("missing")


def test_a_toml_integer_is_an_integer_not_an_integral_float() -> None:
    table = Table({"node_id": 1.0, "seed": 3}, "t.toml")
    with pytest.raises(ConfigError, match=r"t.toml: 'node_id': an integer in \[1, 127\], got 1.0"):
        table.integer("node_id", at_least=1, at_most=127)
    assert table.integer("seed", at_least=0) == 3
    with pytest.raises(ConfigError, match="'seed': an integer"):
        Table({"seed": True}, "t.toml").integer("seed")
