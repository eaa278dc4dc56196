"""Shared test helpers: modified presets, the direct engine's drives kept for a test to see,
and a check that no test leaks threads."""

from __future__ import annotations

import os
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from drive_emulator.direct_drive import DirectDrive
from drive_emulator.params import AxisParams
from drive_emulator.presets import parse_preset, preset_path
from kernel.tables import read_toml


def preset_data(name: str) -> dict[str, Any]:
    """The parsed TOML of a shipped preset, to modify in a test."""
    return read_toml(preset_path(name))


def axis_with(name: str, axis: str, changes: dict[str, Any]) -> AxisParams:
    """An axis of a shipped preset with dotted-key changes, e.g. {"friction.model": "none"}.

    A value of None deletes the key.
    """
    data = preset_data(name)
    table = data["axes"][axis]
    for dotted, value in changes.items():
        *path, leaf = dotted.split(".")
        node = table
        for part in path:
            node = node.setdefault(part, {})
        if value is None:
            node.pop(leaf, None)
        else:
            node[leaf] = value
    return parse_preset(data, f"{name}.toml (modified)").axes[axis]


def process_state(pid: int) -> tuple[str, int] | None:
    """(state letter, parent pid) of a process from /proc, None if it is gone."""
    try:
        with open(f"/proc/{pid}/stat") as f:
            fields = f.read().rsplit(")", 1)[1].split()
    except OSError:
        return None
    return fields[0], int(fields[1])


def child_processes(parent: int) -> set[int]:
    """Pids of ``parent``'s children that are still running (zombies excluded)."""
    children = set()
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            state = process_state(int(entry))
            if state is not None and state[1] == parent and state[0] != "Z":
                children.add(int(entry))
    return children


PROCESS_WIDE_CHILDREN = ("multiprocessing.resource_tracker",)
"""Helper processes a library keeps for the life of the process once used (multiprocessing's
resource tracker, started by the first spawned process: Dask's local workers)."""


def _process_wide(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/cmdline", "rb") as f:
            cmdline = f.read().decode(errors="replace")
    except OSError:
        return False
    return any(name in cmdline for name in PROCESS_WIDE_CHILDREN)


def _live_children() -> set[int]:
    return {pid for pid in child_processes(os.getpid()) if not _process_wide(pid)}


PROCESS_WIDE_THREADS = ("Dask-Offload",)
"""Threads a library keeps for the life of the process once used (distributed's offload
executor), not a test's to stop."""


@pytest.fixture(autouse=True)
def no_leaks() -> Iterator[None]:
    """Every test must stop the threads and processes it starts (buses, drive nodes,
    recorders, emulated drives)."""
    before = set(threading.enumerate())
    children_before = _live_children() if os.path.isdir("/proc") else set()
    yield
    deadline = time.monotonic() + 2.0
    while True:
        leaked = [
            t
            for t in threading.enumerate()
            if t not in before and t.is_alive() and not t.name.startswith(PROCESS_WIDE_THREADS)
        ]
        processes = (_live_children() - children_before) if os.path.isdir("/proc") else set()
        if not (leaked or processes) or time.monotonic() > deadline:
            break
        time.sleep(0.01)
    assert not leaked, f"threads left running: {[t.name for t in leaked]}"
    assert not processes, f"child processes left running: {sorted(processes)}"


P2P_TRIALS = ("ballscrew-x-p2p-none", "ballscrew-x-p2p-sinc")
"""000's P2P stop (1.3 s at 2000 Hz, two zero-velocity regions), without and with the sinc
compensator: short recordings with regions to zoom on, for the pictures and the report page."""


@pytest.fixture(scope="session")
def p2p_recordings(tmp_path_factory: pytest.TempPathFactory) -> list[Path]:
    """:data:`P2P_TRIALS` recorded by the direct engine (drive truth kept) into one folder as
    ``hil reproduce ballscrew`` names them (``TRIAL.mcap``); nothing else is in the folder."""
    from hil.trial.direct import run_direct
    from hil.trial.prepare import prepare_trial
    from hil.trial.spec import load_trial

    folder = tmp_path_factory.mktemp("reproduce-ballscrew")
    paths = []
    for name in P2P_TRIALS:
        path = folder / f"{name}.mcap"
        run_direct(prepare_trial(load_trial(name), output=path), record=True)
        paths.append(path)
    return paths


@pytest.fixture
def direct_drives(monkeypatch: pytest.MonkeyPatch) -> list[DirectDrive]:
    """The drives the direct engine commands in this test's last run, in node-id order, kept
    as it builds them (the engine's own ``_drives``, wrapped): what a test reads or writes as
    an SDO would, mid-run or after it."""
    import hil.trial.direct as direct_engine

    kept: list[DirectDrive] = []
    drives_of = direct_engine._drives

    def keep(trial: Any) -> tuple[list[DirectDrive], list[DirectDrive]]:
        ours, others = drives_of(trial)
        kept[:] = ours
        return ours, others

    monkeypatch.setattr(direct_engine, "_drives", keep)
    return kept
