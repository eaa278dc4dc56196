"""Identified parameters written as a compensator-parameter file (the format of
``hil/compensation/presets/PLANT.toml``), which ``hil run --parameters FILE`` reads.

Writing into an existing file merges: the sections the experiment identified replace those of
the file (key by key within a kind's table), the others are kept, so that the experiments of
one machine fill one file. A file that is not a compensator-parameter file, or one of another
plant, is refused unless ``overwrite`` (then it is replaced).
"""

from __future__ import annotations

import math
import os
import tomllib
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from kernel.errors import ConfigError

__all__ = ["merge_parameters", "to_toml", "write_parameters"]

HEADER = "# Compensator parameters identified by `hil identify` (hil/compensation/presets format)\n"


def _value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if not math.isfinite(v):
            raise ValueError(f"a finite number, got {v!r}")
        return repr(v)
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, list | tuple):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    raise TypeError(f"no TOML value for {v!r}")


def _key(k: str) -> str:
    return k if k.replace("-", "").replace("_", "").isalnum() else _value(k)


def to_toml(data: Mapping[str, Any], prefix: str = "") -> str:
    """TOML text of nested tables of numbers, strings, booleans and lists of them."""
    lines: list[str] = []
    tables: list[tuple[str, Mapping[str, Any]]] = []
    for k, v in data.items():
        if isinstance(v, Mapping):
            tables.append((k, v))
        else:
            lines.append(f"{_key(k)} = {_value(v)}")
    text = "\n".join(lines) + ("\n" if lines else "")
    for k, v in tables:
        name = f"{prefix}.{_key(k)}" if prefix else _key(k)
        body = to_toml(v, name)
        if any(not isinstance(x, Mapping) for x in v.values()) or not v:
            text += f"\n[{name}]\n"
        text += body
    return text


def merge_parameters(old: Mapping[str, Any], new: Mapping[str, Any]) -> dict[str, Any]:
    """``old`` with ``new``'s tables merged in (recursively; values replaced)."""
    out: dict[str, Any] = dict(old)
    for k, v in new.items():
        if isinstance(v, Mapping) and isinstance(out.get(k), Mapping):
            out[k] = merge_parameters(out[k], v)
        else:
            out[k] = v
    return out


def write_parameters(
    path: Path, plant: str, sections: Mapping[str, Any], *, overwrite: bool = False
) -> str:
    """Write (or merge into ``path``) the identified ``sections`` of ``plant``; returns what
    was done ("wrote", "merged into" or "replaced").

    :raises ConfigError: naming the file: not a compensator-parameter file of ``plant`` and no
        ``overwrite``.
    """
    data: dict[str, Any] = {"plant": plant, **sections}
    action = "wrote"
    if path.exists():
        try:
            old = tomllib.loads(path.read_text(encoding="utf-8"))
            kind = "other" if old.get("plant") != plant or "kinds" not in old else "ours"
        except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError):
            old, kind = {}, "not"
        if kind == "ours":
            data, action = merge_parameters(old, data), "merged into"
        elif not overwrite:
            what = (
                f"a compensator-parameter file of plant {old.get('plant')!r}"
                if kind == "other" and "kinds" in old
                else "not a compensator-parameter file (plant, [kinds])"
            )
            raise ConfigError(
                str(path), "-", f"exists and is {what}; give --overwrite to replace it"
            )
        else:
            action = "replaced"
    path.parent.mkdir(parents=True, exist_ok=True)
    temporary = path.with_name(path.name + ".tmp")
    temporary.write_text(HEADER + to_toml(data), encoding="utf-8")
    os.replace(temporary, path)
    return action
