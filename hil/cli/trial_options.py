"""The options that change a trial from the command line (``--plant``, ``--controller``,
``--reference``, ``--compensator``), checked by click against the shipped names and kinds, so
that a bad value is named by its option at once; and the words that name the options used,
for errors the trial's own checks find later (``trial.toml with --rate 3``).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any, TypeVar

import click

from drive_emulator.preset_files import preset_names
from hil.kinds import COMPENSATORS, CONTROLLERS, REFERENCES, kind_names
from kernel.errors import ConfigError

__all__ = ["PresetName", "kind_options", "options_used", "with_options"]

F = TypeVar("F", bound=Callable[..., Any])


class PresetName(click.ParamType):  # type: ignore[type-arg]
    """A shipped plant preset's name, or a preset file (``.toml``) that exists."""

    name = "plant"

    def get_metavar(self, param: click.Parameter, ctx: click.Context | None = None) -> str:
        return f"[{'|'.join(preset_names())}|FILE.toml]"

    def convert(self, value: Any, param: click.Parameter | None, ctx: click.Context | None) -> str:
        text = str(value)
        if text in preset_names():
            return text
        if text.endswith(".toml"):
            if Path(text).is_file():
                return text
            self.fail(f"{text!r}: no such preset file", param, ctx)
        self.fail(
            f"{text!r} is not a plant preset; one of {', '.join(preset_names())}, or a .toml "
            "preset file",
            param,
            ctx,
        )


def kind_options(func: F) -> F:
    """``--plant``, ``--controller``, ``--reference`` and ``--compensator``, as choices (see
    ``hil presets`` for each kind's parameters)."""
    options = (
        click.option("--plant", type=PresetName(), default=None, help="plant preset (emulated "
                     "drive)"),
        click.option("--controller", "controller_kind", type=click.Choice(
            kind_names(CONTROLLERS)), default=None, help="controller kind"),
        click.option("--reference", "reference_kind", type=click.Choice(
            kind_names(REFERENCES)), default=None, help="reference kind"),
        click.option("--compensator", "compensator_kind", type=click.Choice(
            kind_names(COMPENSATORS)), default=None,
            help="compensator kind, with the plant's identified parameters"),
    )  # fmt: skip
    for option in reversed(options):
        func = option(func)
    return func


def options_used(ctx: click.Context, names: Mapping[str, str]) -> list[str]:
    """``--rate 3``-style words for each of the parameters ``names`` (parameter -> option) set
    on the command line of ``ctx``."""
    used = []
    for param, option in names.items():
        source = ctx.get_parameter_source(param)
        value = ctx.params.get(param)
        if source is click.core.ParameterSource.COMMANDLINE and value is not None:
            used.append(option if value is True else f"{option} {value}")
    return used


def with_options(err: ConfigError, source: str, used: list[str]) -> ConfigError:
    """``err`` as found in ``source``, saying which command-line options changed it (a value
    that the trial's checks refuse may come from an option, not from the file)."""
    if not used or err.source != source:
        return err
    return ConfigError(f"{err.source} with {' '.join(used)}", err.key, err.expected)
