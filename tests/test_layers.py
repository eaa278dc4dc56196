"""The package layers, read from the imports of every module (nothing is imported to check).

Lowest first: ``kernel`` (errors, parameter checks, TOML tables) and ``friction`` stand on
nothing of the bench; ``protocols`` (what both ends of the link read) on the kernel; the
emulated drive on those three; ``hil`` (the controller application) on all of them, but only
its trial set-up reads the emulated plant's presets and only ``hil drive`` runs the emulator.
Inside ``hil`` the pure layers (references, compensators, controllers, analysis) touch no bus,
socket, process or file format library, and no module imports its way back round to itself.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from tests.import_graph import PACKAGES, Module, cycles, graph, modules

MODULES = modules()
EDGES = graph(MODULES)

ALLOWED: dict[str, set[str]] = {
    "kernel": set(),
    "friction": {"kernel"},
    "protocols": {"kernel"},
    "drive_emulator": {"kernel", "friction", "protocols"},
    "hil": {"kernel", "friction", "protocols", "drive_emulator"},
}
"""Top-level package -> the bench packages it may import."""

HIL_LAYERS: dict[str, set[str]] = {
    "hil.bus": set(),
    "hil.kinds": set(),
    "hil.reference": {"hil.kinds"},
    "hil.compensation": {"hil.kinds", "hil.reference"},
    "hil.control": {"hil.kinds", "hil.reference", "hil.compensation"},
    "hil.link": {"hil.bus.load"},
    "hil.recording": set(),
    "hil.analysis": {"hil.recording", "hil.bus.load"},
    "hil.trial": {
        "hil.bus", "hil.reference", "hil.compensation", "hil.control", "hil.link",
        "hil.recording", "hil.analysis", "hil.stop",
    },
    "hil.plots": {"hil.recording", "hil.analysis"},
    "hil.report": {"hil.plots", "hil.recording", "hil.analysis", "hil.sweep", "hil.trial"},
    "hil.export": {"hil.recording", "hil.analysis", "hil.link.pdo_plan"},
    "hil.identify": {
        "hil.plots", "hil.bus", "hil.link", "hil.reference", "hil.compensation", "hil.control",
        "hil.recording", "hil.analysis", "hil.trial",
    },
    "hil.sweep": {
        "hil.plots", "hil.bus", "hil.link", "hil.reference", "hil.compensation", "hil.control",
        "hil.recording", "hil.analysis", "hil.trial",
    },
    "hil.commission": {"hil.bus", "hil.link"},
    "hil.cli": {
        "hil.bus", "hil.link.mode", "hil.recording", "hil.analysis", "hil.trial", "hil.stop",
        "hil.sweep", "hil.plots", "hil.identify", "hil.kinds", "hil.report", "hil.export",
        "hil.commission",
    },
}  # fmt: skip
"""Sub-package of ``hil`` -> what of the other sub-packages it may import (a package with all
its modules, or one module; ``hil`` itself, the version, is open to all)."""

DRIVE_EMULATOR_USERS: dict[str, set[str]] = {
    "hil.cli.drive_cmd": {
        "drive_emulator.host",
        "drive_emulator.overrides",
        "drive_emulator.truth_stream",
    },
    "hil.cli.presets_cmd": {"drive_emulator.presets"},
    "hil.cli.trial_options": {"drive_emulator.preset_files"},
    "hil.trial.prepare": {"drive_emulator.presets", "drive_emulator.plant"},
    "hil.trial.plan": {"drive_emulator.presets"},
    "hil.trial.direct": {
        "drive_emulator.direct_drive",
        "drive_emulator.host",
        "drive_emulator.presets",
    },
    "hil.trial.spec": {"drive_emulator.preset_files", "drive_emulator.overrides"},
    "hil.trial.check": {"drive_emulator.presets"},
}
"""The only modules of ``hil`` that import the emulated drive, and what they import of it."""

PURE = ("friction", "hil.reference", "hil.compensation", "hil.control", "hil.analysis")
"""Packages of stepped or computed numbers only."""
IO_LIBRARIES = frozenset(
    {"can", "socket", "subprocess", "threading", "multiprocessing", "mcap", "msgpack", "click",
     "select", "signal"}
)  # fmt: skip
"""Libraries a pure package must not import itself."""


def _bench(name: str) -> str | None:
    top = name.split(".")[0]
    return top if top in PACKAGES else None


def _hil_layer(name: str) -> str:
    return ".".join(name.split(".")[:2])


def _within(module: str, allowed: str) -> bool:
    return module == allowed or module.startswith(allowed + ".")


@pytest.mark.parametrize("module", sorted(MODULES))
def test_each_module_imports_only_the_layers_below_it(module: str) -> None:
    m: Module = MODULES[module]
    for target in sorted(EDGES[module]):
        package = _bench(target)
        assert package == m.package or package in ALLOWED[m.package], f"{module} -> {target}"
        if m.package == "hil" and package == "hil":
            own, other = _hil_layer(module), _hil_layer(target)
            allowed = HIL_LAYERS.get(own, set())
            if own != other and other != "hil" and module != "hil.__main__":
                assert any(_within(target, a) for a in allowed), f"{module} -> {target}"
        if m.package == "hil" and package == "drive_emulator":
            assert target in DRIVE_EMULATOR_USERS.get(module, set()), f"{module} -> {target}"


@pytest.mark.parametrize("package", PURE)
def test_pure_layers_touch_no_io(package: str) -> None:
    for name, m in MODULES.items():
        if name == package or name.startswith(package + "."):
            used = {imported.split(".")[0].split(":")[0] for imported in m.imports} & IO_LIBRARIES
            assert not used, f"{name} imports {sorted(used)}"


def test_no_import_cycles() -> None:
    assert cycles(EDGES) == []


def test_the_graph_sees_what_it_must(tmp_path: Path) -> None:
    """The reading finds absolute, relative, aliased, nested, TYPE_CHECKING and by-name
    imports (not a module named in a docstring), so the checks above can fail."""
    sources = {
        "kernel/__init__.py": "",
        "kernel/a.py": '"""See hil.x for more."""\nimport friction.b as c\n',
        "kernel/b.py": "from . import a\nfrom .a import thing\n",
        "kernel/c.py": (
            "from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    import protocols.d\n"
            "def f():\n    import importlib\n    return importlib.import_module('hil.x')\n"
        ),
        "friction/__init__.py": "",
        "friction/b.py": "",
        "protocols/__init__.py": "",
        "protocols/d.py": "",
        "hil/__init__.py": "",
        "hil/x.py": "TABLE = {'y': ('kernel.a', 'main')}\n",
    }
    for name, text in sources.items():
        path = tmp_path / name
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text, encoding="utf-8")
    (tmp_path / "drive_emulator").mkdir()
    edges = graph(modules(tmp_path))
    assert edges["kernel.a"] == {"friction.b"}  # the docstring's hil.x is no import
    assert edges["kernel.b"] == {"kernel.a"}
    assert edges["kernel.c"] == {"protocols.d", "hil.x"}
    assert edges["hil.x"] == {"kernel.a"}
    assert cycles(edges) == []
    assert cycles({**edges, "kernel.a": {"kernel.c"}}) == [["hil.x", "kernel.a", "kernel.c"]]
    assert cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
    # and in the bench itself: a lazy import inside a function, the CLI's table of commands
    assert "drive_emulator.presets" in EDGES["hil.trial.prepare"]
    assert "hil.cli.run_cmd" in EDGES["hil.cli.main"]
