"""Where the plant presets are: TOML files shipped in ``drive_emulator/presets/``, found by
name (or a path ending in ``.toml``). Reading them is :mod:`drive_emulator.presets`; this
module is what a caller needs to check a name at once, without loading the plant models."""

from __future__ import annotations

from pathlib import Path

from kernel.tables import ShippedFiles

__all__ = ["PRESETS", "preset_names", "preset_path"]

PRESETS = ShippedFiles("drive_emulator", "presets", "plant preset")


def preset_names() -> list[str]:
    """Names of the presets shipped with the package."""
    return PRESETS.names()


def preset_path(name: str) -> Path:
    """The file of a shipped preset, or of a path to a preset file.

    :raises ConfigError: for a name that is not shipped (the message lists the shipped ones).
    """
    return PRESETS.path(name)
