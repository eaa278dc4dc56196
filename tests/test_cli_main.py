"""The hil command loads a subcommand's module only when that subcommand runs."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import click
import pytest
from click.testing import CliRunner

from hil.cli.main import COMMANDS, cli


def test_help_lists_every_subcommand() -> None:
    result = CliRunner().invoke(cli, ["--help"])
    assert result.exit_code == 0
    for name in COMMANDS:
        assert f"  {name} " in result.output


def test_the_drive_command_does_not_load_the_controller_side() -> None:
    """The emulated drive's process starts with the drive and the bus only (no controllers,
    no analysis, no trial runner): it starts at every trial."""
    probe = (
        "import sys; from hil.cli.main import cli; import click; "
        "cli.get_command(click.Context(cli), 'drive'); "
        "print(sorted(m for m in sys.modules if m.startswith(('hil.control', 'hil.analysis', "
        "'hil.trial', 'hil.compensation', 'scipy.signal'))))"
    )
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


@pytest.mark.parametrize(
    ("args", "message", "code"),
    [
        (["--plant", "nosuch"], "Error: Invalid value for '--plant': 'nosuch' is not a plant", 2),
        (["--compensator", "gsm"], "Error: Invalid value for '--compensator': 'gsm' is not", 2),
        (["--controller", "p"], "Error: Invalid value for '--controller': 'p' is not one of", 2),
        (["--reference", "sin"], "Error: Invalid value for '--reference': 'sin' is not one", 2),
        (["TRIAL"], "Error: TRIAL: 'speling': unknown key", 1),
    ],
)
def test_hil_run_reports_a_bad_plant_kind_or_key_before_loading_the_heavy_parts(
    tmp_path: Path, args: list[str], message: str, code: int
) -> None:
    """The trial, the plant and the kinds are checked with the TOML reader, the preset names
    and the kinds' catalogue alone (no controllers, recorder, analysis, scipy, mcap or
    python-can loaded), so the answer comes at once; a bad option value is named by its
    option (a usage error, status 2), not blamed on the shipped trial file."""
    trial = tmp_path / "t.toml"
    trial.write_text(
        'name = "t"\nplant = "hapticmaster-z"\nspeling = 1\n'
        '[controller]\nkind = "pd"\n[reference]\nkind = "reversal"\n',
        encoding="utf-8",
    )
    args = [str(trial) if a == "TRIAL" else a for a in args]
    probe = (
        "import sys; from hil.cli.main import cli\n"
        f"try: cli.main({['run', *args]!r}, standalone_mode=True)\n"
        "except SystemExit as e: code = e.code\n"
        "heavy = sorted(m for m in sys.modules if m.split('.')[0] in "
        "('scipy', 'mcap', 'can', 'numpy', 'canopen') or m.startswith(('hil.control', "
        "'hil.analysis', 'hil.recording', 'hil.trial.prepare', 'hil.trial.runner')))\n"
        "print(code, heavy)"
    )
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, timeout=60)
    assert out.stdout.strip() == f"{code} []", out.stdout + out.stderr
    assert message in out.stderr.replace(str(trial), "TRIAL"), out.stderr
    assert "presets/" not in out.stderr  # not blamed on a shipped file


def test_an_option_that_makes_the_trial_invalid_is_named_in_the_error() -> None:
    """--rate 3 puts 002's 8 Hz lead zero above Nyquist: the shipped file is fine, the option
    is not, and the error says so; found by the trial's check, before any process, bus or
    recording starts (no python-can, MCAP, recorder, trial runner or scipy.signal loaded)."""
    probe = (
        "import sys; from hil.cli.main import cli\n"
        "try: cli.main(['run', 'hapticmaster-pd-gms', '--rate', '3'], standalone_mode=True)\n"
        "except SystemExit as e: code = e.code\n"
        "print(code, sorted(m for m in ('scipy.signal', 'hil.trial.runner', 'hil.trial.direct',"
        " 'hil.trial.prepare', 'can', 'mcap', 'hil.recording') if m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, timeout=60)
    assert out.stdout.strip() == "1 []", out.stdout + out.stderr
    assert "hapticmaster-pd-gms.toml with --rate 3.0: 'controller.f_zero':" in out.stderr


def test_an_unknown_subcommand_is_a_usage_error() -> None:
    result = CliRunner().invoke(cli, ["nonsense"])
    assert result.exit_code == 2
    assert "No such command 'nonsense'" in result.output


def test_an_emulated_trials_bus_keeps_the_python_can_keywords_of_the_benchs_interface(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """No interface, channel or port on the command line: the emulated drive gets a port of
    its own, with what the python-can configuration says of the bench's interface."""
    from hil.cli.bus_options import BusOptions
    from hil.cli.run_cmd import _bus

    monkeypatch.setenv("CAN_CONFIG", '{"wire_time": true, "spin_window": 0.0}')
    options = BusOptions(None, None, None, None, None, explicit=False)
    config = _bus(options, real_drive=False, spin_window=None)
    assert config.interface == "udp_loopback" and config.port != 43113  # a fresh port
    assert dict(config.extra) == {"wire_time": True, "spin_window": 0.0}
    assert _bus(options, real_drive=False, spin_window=0.001).extra["spin_window"] == 0.001
    monkeypatch.setenv("CAN_INTERFACE", "virtual")  # another interface's keywords stay its own
    assert dict(_bus(options, real_drive=False, spin_window=None).extra) == {}
    assert _bus(options, real_drive=True, spin_window=None).interface == "virtual"


@pytest.mark.parametrize("command", ["plot", "report"])
def test_plot_and_report_name_a_missing_file_before_loading_matplotlib(
    tmp_path: Path, command: str
) -> None:
    """A typo in a recording's name is answered at once: matplotlib (a second to import) is
    loaded only when there is something to draw."""
    missing = tmp_path / "nosuch.mcap"
    args = [
        command,
        str(missing),
        "--out",
        str(tmp_path / ("page.html" if command == "report" else "plots")),
    ]
    probe = (
        "import sys; from hil.cli.main import cli\n"
        f"try: cli.main({args!r}, standalone_mode=True)\n"
        "except SystemExit as e: code = e.code\n"
        "print(code, sorted(m for m in sys.modules if m.split('.')[0] == 'matplotlib')[:3])"
    )
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, timeout=60)
    assert out.stdout.strip() == "1 []", out.stdout + out.stderr
    assert out.stderr.count("\n") == 1 and str(missing) in out.stderr, out.stderr
    assert not (tmp_path / "page.html").exists() and not (tmp_path / "plots").exists()


@pytest.mark.parametrize("name", ["r.mcap", "r.blf", "r.parquet", "report"])
def test_a_report_is_never_written_over_a_recording_or_an_export(tmp_path: Path, name: str) -> None:
    kept = tmp_path / name
    kept.write_bytes(b"recorded bytes")
    result = CliRunner().invoke(cli, ["report", str(tmp_path), "--out", str(kept)])
    assert result.exit_code == 1
    assert (
        "--out" in result.stderr and ".html" in result.stderr and "Traceback" not in result.output
    )
    assert kept.read_bytes() == b"recorded bytes"


def test_another_kind_on_the_command_line_drops_the_files_table_for_the_old_kind(
    tmp_path: Path,
) -> None:
    """A trial file with a full GMS table run with --compensator static takes the plant's
    static parameters (the GMS table is not the static kind's), and --controller pd asks for
    the pd kind's own keys instead of blaming the file's hapticmaster-pd keys."""
    from hil.recording import read_recording

    trial = tmp_path / "t.toml"
    trial.write_text(
        'name = "t"\nplant = "hapticmaster-z"\n[controller]\nkind = "hapticmaster-pd"\n'
        'k = 316000.0\n[reference]\nkind = "reversal"\n[compensator]\nkind = "gms"\n'
        "[compensator.positive]\ncoulomb = 33.0\nstatic = 43.0\nviscous = 150.0\n"
        "stribeck_velocity = 0.0025\nshape = 0.7\n[compensator.gms]\n"
        "stiffnesses = [1.1e7]\nsaturation_forces = [40.0]\nattraction = 1.0e4\n",
        encoding="utf-8",
    )
    out = tmp_path / "s.mcap"
    args = ["run", str(trial), "--compensator", "static", "--engine", "direct",
            "--duration", "0.05", "--out", str(out)]  # fmt: skip
    result = CliRunner().invoke(cli, args)
    assert result.exit_code == 0, result.output
    resolved = read_recording(out).metadata["trial"]["resolved"]
    assert '"compensator_kind": "static"' in resolved and '"gms"' not in resolved
    args = ["run", str(trial), "--controller", "pd", "--engine", "direct", "--duration", "0.05",
            "--out", str(tmp_path / "p.mcap")]  # fmt: skip
    result = CliRunner().invoke(cli, args)
    assert result.exit_code == 1 and "with --controller pd" in result.output
    assert "'k'" not in result.output and "kp" in result.output


def test_an_existing_output_is_refused_with_the_flag_of_the_command_that_met_it() -> None:
    """The library says a recording exists; the command names its own flag to replace it:
    --force for run, reproduce and export, --overwrite for identify (whose --force names a
    CSV column); a command that never replaces an output names none."""
    from hil.cli.common import overwrite_hint

    ctx = click.Context(cli)
    hints = {name: overwrite_hint(cli.get_command(ctx, name)) for name in COMMANDS}
    assert hints["run"] == hints["reproduce"] == hints["export"] == "; use --force to overwrite it"
    assert hints["identify"] == "; use --overwrite to overwrite it"
    assert hints["analyze"] == hints["sweep"] == ""
