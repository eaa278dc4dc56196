"""build_controller: every kind, and one-line ConfigErrors naming the file, the key, the range."""

from __future__ import annotations

import math

import pytest

from hil.control import PD, PID, HapticMasterController, build_controller
from kernel.errors import ConfigError

H = 1.0 / 2000.0
SRC = "trial.toml"


def test_every_kind_builds_its_controller() -> None:
    pd = build_controller("pd", {"kp": 2e5, "kd": 1e3, "derivative_filter_hz": 200}, H, SRC)
    assert type(pd) is PD and pd.kp == 2e5 and pd.h == H
    pid = build_controller(
        "pid",
        {"kp": 2e5, "ki": 1e6, "kd": 1e3, "derivative_filter_hz": 200, "integral_limit": 50},
        H,
        SRC,
    )
    assert type(pid) is PID and pid.integral_limit == 50.0
    default = build_controller("pid", {"kp": 1, "ki": 1, "kd": 0, "derivative_filter_hz": 1}, H)
    assert isinstance(default, PID) and default.integral_limit == math.inf
    hm = build_controller("hapticmaster-pid", {"k": 3e5}, 1 / 2500, SRC)
    assert isinstance(hm, HapticMasterController)
    assert (hm.f_zero, hm.f_pole, hm.f_int, hm.integral) == (8.0, 500.0, 5.0, True)
    hm_pd = build_controller("hapticmaster-pd", {"k": 3e5, "f_zero": 10.0}, 1 / 2500, SRC)
    assert isinstance(hm_pd, HapticMasterController)
    assert not hm_pd.integral and hm_pd.f_zero == 10.0


@pytest.mark.parametrize(
    "kind, params, key, fragment",
    [
        ("pd", {"kp": 1, "kd": 1, "derivative_filter_hz": 1, "ki": 1}, "ki", "not a parameter"),
        ("pd", {"kp": 1, "derivative_filter_hz": 1}, "kd", "required"),
        ("pid", {"kp": 1, "kd": 1, "derivative_filter_hz": 1}, "ki", "required"),
        ("hapticmaster-pd", {"k": 1, "f_int": 5}, "f_int", "not a parameter"),
        ("hapticmaster-pid", {"f_zero": 8}, "k", "required"),
        (
            "pd",
            {"kp": 1, "kd": 1, "derivative_filter_hz": 1000},
            "derivative_filter_hz",
            "(0, 1000) Hz",
        ),
        ("pd", {"kp": -1, "kd": 1, "derivative_filter_hz": 10}, "kp", "(0, inf) N/m"),
        ("pd", {"kp": 1, "kd": -1, "derivative_filter_hz": 10}, "kd", "[0, inf) N s/m"),
        ("pd", {"kp": "1", "kd": 1, "derivative_filter_hz": 10}, "kp", "got '1'"),
        ("pd", {"kp": True, "kd": 1, "derivative_filter_hz": 10}, "kp", "got True"),
        ("pd", {"kp": math.nan, "kd": 1, "derivative_filter_hz": 10}, "kp", "got nan"),
        ("pd", {"kp": math.inf, "kd": 1, "derivative_filter_hz": 10}, "kp", "got inf"),
        (
            "pid",
            {"kp": 1, "ki": 1, "kd": 1, "derivative_filter_hz": 10, "integral_limit": 0},
            "integral_limit",
            "(0, inf] N",  # inf itself is admitted: no limit
        ),
        ("hapticmaster-pid", {"k": 1, "f_pole": 1500}, "f_pole", "(0, 1000) Hz"),
        ("hapticmaster-pd", {"k": 1, "prewarp_hz": -1}, "prewarp_hz", "(0, 1000) Hz"),
        ("lqr", {}, "kind", "one of pd, pid, hapticmaster-pd, hapticmaster-pid"),
    ],
)
def test_bad_tables_are_one_line_config_errors(
    kind: str, params: dict[str, object], key: str, fragment: str
) -> None:
    with pytest.raises(ConfigError) as info:
        build_controller(kind, params, H, SRC)
    err = info.value
    assert err.source == SRC
    assert err.key == key
    assert fragment in err.expected
    assert str(err).startswith(f"{SRC}: '{key}': ")
    assert "\n" not in str(err)


def test_bad_sample_time_names_h() -> None:
    with pytest.raises(ConfigError) as info:
        build_controller("hapticmaster-pd", {"k": 1}, 0.0, SRC)
    assert (info.value.source, info.value.key) == (SRC, "h")
