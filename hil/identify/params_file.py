"""Identified parameters written as a compensator-parameter file (the format of
``hil/compensation/presets/PLANT.toml``), which ``hil run --parameters FILE`` reads.

Writing into an existing file merges: the sections the experiment identified replace those of
the file (key by key within a kind's table), the others are kept, so that the experiments of
one machine fill one file; the file's comments and layout are kept too (tomlkit edits the text
in place; tomllib only reads). A file that is not a compensator-parameter file, or one of
another plant, is refused unless ``overwrite`` (then it is replaced).
"""

from __future__ import annotations

import math
import os
import tempfile
import tomllib
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from kernel.errors import ConfigError
from kernel.tables import deep_merge

__all__ = ["check_target", "merge_parameters", "to_toml", "write_parameters"]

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
    return deep_merge(old, new)


def check_target(path: Path, plant: str, *, overwrite: bool = False) -> str:
    """What writing ``plant``'s parameters to ``path`` would do: "merged into" (the file is
    one of ``plant``'s), "wrote" or "replaced". Called before an experiment runs too, so that
    a refused ``--out`` is said at once, not after the trials.

    :raises ConfigError: naming the file: not a compensator-parameter file of ``plant`` and no
        ``overwrite``.
    """
    if not path.exists():
        return "wrote"
    try:
        old = tomllib.loads(path.read_text(encoding="utf-8"))
        kind = "other" if old.get("plant") != plant or "kinds" not in old else "ours"
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError):
        old, kind = {}, "not"
    if kind == "ours":
        return "merged into"
    if overwrite:
        return "replaced"
    what = (
        f"a compensator-parameter file of plant {old.get('plant')!r}"
        if kind == "other" and "kinds" in old
        else "not a compensator-parameter file (plant, [kinds])"
    )
    raise ConfigError(str(path), "-", f"exists and is {what}; give --overwrite to replace it")


def write_parameters(
    path: Path, plant: str, sections: Mapping[str, Any], *, overwrite: bool = False
) -> str:
    """Write (or merge into ``path``) the identified ``sections`` of ``plant``; returns what
    was done ("wrote", "merged into" or "replaced").

    :raises ConfigError: naming the file: not a compensator-parameter file of ``plant`` and no
        ``overwrite`` (:func:`check_target`).
    """
    action = check_target(path, plant, overwrite=overwrite)
    new = {"plant": plant, **sections}
    if action == "merged into":
        text = _merged_text(path.read_text(encoding="utf-8"), new)
    else:
        text = HEADER + to_toml(new)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, name = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".partial", dir=path.parent)
    temporary = Path(name)
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as stream:
            stream.write(text)
        os.replace(temporary, path)
    finally:
        temporary.unlink(missing_ok=True)
    return action


def _merged_text(text: str, new: Mapping[str, Any]) -> str:
    """``text`` (a parameter file's TOML) with ``new``'s tables merged in as
    :func:`merge_parameters` merges them, its comments and layout kept."""
    import tomlkit
    from tomlkit.items import Table

    document = tomlkit.parse(text)

    def merge(into: Any, values: Mapping[str, Any]) -> None:
        for key, value in values.items():
            here = into.get(key)
            if isinstance(value, Mapping) and isinstance(here, Table | dict):
                merge(here, value)
            elif isinstance(value, Mapping):
                into[key] = tomlkit.table()
                merge(into[key], value)
            else:
                into[key] = list(value) if isinstance(value, tuple) else value

    merge(document, new)
    return tomlkit.dumps(document)
