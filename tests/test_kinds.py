"""The catalogue of kinds (hil.kinds) and the factories agree both ways: every kind listed is
one the factory builds (its refusals name a parameter, never the kind), no other kind is
built, and the controllers' listed parameters are those the factory reads."""

from __future__ import annotations

import pytest

from hil.compensation.factory import build_compensator
from hil.control import factory as control_factory
from hil.kinds import COMPENSATORS, CONTROLLERS, REFERENCES, kind_names
from hil.reference.factory import build_reference
from kernel.errors import ConfigError

H = 1.0 / 2500.0


def test_the_controllers_listed_are_those_built_with_the_keys_listed() -> None:
    keys = control_factory._KEYS
    assert set(keys) == set(kind_names(CONTROLLERS))
    for kind in CONTROLLERS:
        required, optional = keys[kind.name]
        for key in (*required, *optional):
            assert key in kind.keys, (kind.name, key)


@pytest.mark.parametrize("name", kind_names(REFERENCES))
def test_every_reference_kind_listed_is_built(name: str) -> None:
    try:
        build_reference(name, {}, "t.toml")
    except ConfigError as err:  # a required key is missing: the kind itself was taken
        assert err.key != "kind", err


@pytest.mark.parametrize("name", kind_names(COMPENSATORS))
def test_every_compensator_kind_listed_is_built(name: str) -> None:
    try:
        build_compensator(name, {}, "t.toml", H)
    except ConfigError as err:
        assert err.key != "kind", err


def test_a_kind_not_listed_is_refused_naming_the_kind() -> None:
    with pytest.raises(ConfigError) as reference:
        build_reference("spiral", {}, "t.toml")
    with pytest.raises(ConfigError) as controller:
        control_factory.build_controller("bang-bang", {}, H, "t.toml")
    with pytest.raises(ConfigError) as compensator:
        build_compensator("magic", {}, "t.toml", H)
    assert reference.value.key == controller.value.key == "kind"
    assert "spiral" in str(reference.value) and "bang-bang" in str(controller.value)
    assert "magic" in str(compensator.value)
