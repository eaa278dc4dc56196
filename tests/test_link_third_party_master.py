"""A third-party CANopen master (canopen's Network + BaseNode402, built from the shipped EDS)
drives the emulated drive running as its own process (``python -m hil drive``) over
udp_loopback: NMT, SDO, CiA 402 state machine to OPERATION ENABLED in CST, position back."""

from __future__ import annotations

import signal
import time

import canopen
import pytest

from hil.bus import BusConfig
from protocols.od import eds_path
from tests.bench_support import drive_process

NODE_ID = 3
SYNC_PERIOD = 0.002  # s


def test_canopen_base_node_402_drives_the_emulated_drive_process() -> None:
    config = BusConfig.for_trial()
    with drive_process(config, "hapticmaster-z", node_id=NODE_ID) as emulator:
        bus = config.open()
        network = canopen.Network(bus)
        try:
            with eds_path() as eds:
                drive = canopen.BaseNode402(NODE_ID, str(eds))
            # canopen's state waits are sized for an idle machine; this one is shared
            drive.TIMEOUT_SWITCH_STATE_FINAL = 5.0
            drive.TIMEOUT_SWITCH_STATE_SINGLE = 2.0
            drive.TIMEOUT_SWITCH_OP_MODE = 2.0
            drive.TIMEOUT_CHECK_TPDO = 1.0
            network.add_node(drive)
            network.connect()
            drive.sdo[0x1017].raw = 20
            assert drive.nmt.wait_for_heartbeat(timeout=2.0) == "PRE-OPERATIONAL"
            assert drive.sdo[0x1000].raw & 0xFFFF == 402
            assert drive.sdo[0x6502].raw & (1 << 9)  # CST supported
            assert drive.sdo[0x608F][1].raw == 2000  # HapticMaster encoder, counts/rev
            assert drive.sdo[0x6092][1].raw == 10200  # lead 10.2 mm, in um
            assert drive.sdo[0x6076].raw == 136  # rated torque [mN m]
            drive.sdo[0x1006].raw = int(SYNC_PERIOD * 1e6)
            drive.sdo[0x2000].raw = 500  # SYNC-loss limit: 1 s of silence, not 3 periods
            drive.setup_402_state_machine(read_pdos=True)
            drive.nmt.state = "OPERATIONAL"
            deadline = time.monotonic() + 2.0
            while drive.nmt.wait_for_heartbeat(timeout=1.0) != "OPERATIONAL":
                assert time.monotonic() < deadline
            network.sync.start(SYNC_PERIOD)
            drive.tpdo[1].wait_for_reception(timeout=2.0)
            drive.op_mode = "CYCLIC SYNCHRONOUS TORQUE"
            drive.state = "OPERATION ENABLED"
            assert drive.state == "OPERATION ENABLED"
            # 1000 per mille = 0.136 N m = 84 N at the nut: above the 43 N break-away
            drive.rpdo[1]["Target torque"].raw = 1000
            drive.rpdo[1].transmit()
            deadline = time.monotonic() + 5.0
            while drive.tpdo_values.get(0x6064, 0) <= 200:  # 200 counts = 1 mm
                assert time.monotonic() < deadline, "position did not come back"
                drive.tpdo[1].wait_for_reception(timeout=1.0)
            assert drive.sdo[0x6064].raw > 200
            assert drive.tpdo_values[0x606C] > 0
            drive.rpdo[1]["Target torque"].raw = 0
            drive.rpdo[1].transmit()
            drive.state = "SWITCH ON DISABLED"
        finally:
            network.sync.stop()
            network.disconnect()
        assert emulator.proc is not None
        emulator.proc.send_signal(signal.SIGINT)  # Ctrl-C: a clean stop
        assert emulator.stop() == 0
        assert emulator.output == ["stopped"]


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_drive_process_prints_how_to_reach_it_and_stops_cleanly(sig: signal.Signals) -> None:
    config = BusConfig.for_trial()
    with drive_process(config, "xy-stage", node_id=5) as drive:
        assert drive.proc is not None
        drive.proc.send_signal(sig)
        assert drive.stop() == 0
        out = "\n".join(drive.output)
    banner = "\n".join(drive.banner)
    assert f"udp_loopback:{config.channel}:{config.port}" in banner
    assert "node 5: xy-stage axis x" in banner and "node 6: xy-stage axis y" in banner
    assert f"port={config.port}" in banner
    assert "stopped" in out


def test_the_drive_process_opens_the_whole_bus_configuration_it_is_given() -> None:
    """Every keyword argument of the runner's bus reaches the drive's bus, not just the
    interface, channel and port."""
    config = BusConfig.for_trial().with_extra(spin_window=0.0, wire_time=True)
    with drive_process(config, "hapticmaster-z") as drive:
        assert drive.stop() == 0
    banner = "\n".join(drive.banner)
    assert f"udp_loopback:{config.channel}:{config.port} @ 1000000 bit/s" in banner
    assert "bus keyword arguments: spin_window=0.0 wire_time=True" in banner


def test_a_burst_of_signals_still_stops_the_drive_process() -> None:
    """SIGTERM after SIGTERM (a dying runner's death signal, an operator's kill): each lands in
    the handler, possibly inside the previous one; the drive must stop, not deadlock."""
    config = BusConfig.for_trial()
    with drive_process(config, "hapticmaster-z") as drive:
        assert drive.proc is not None
        for _ in range(200):
            drive.proc.send_signal(signal.SIGTERM)
        code = drive.proc.wait(timeout=10.0)  # a TimeoutExpired here is the deadlock
        # 0, or a SIGTERM still queued when the drive had closed its bus and put the default
        # handlers back (its clean-up was done then): never hanging, never another error
        assert code in (0, -signal.SIGTERM)
        assert drive.stop() == code


def test_drive_process_rejects_an_unknown_preset_in_one_line() -> None:
    import subprocess
    import sys

    result = subprocess.run(
        [sys.executable, "-m", "hil", "drive", "--plant", "nonsense", "--port", "20001"],
        capture_output=True,
        text=True,
        timeout=30,
    )
    from drive_emulator.preset_files import preset_names

    assert result.returncode == 2  # a usage error, named by its option
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert lines == [
        "Error: Invalid value for '--plant': 'nonsense' is not a plant preset; one of "
        f"{', '.join(preset_names())}, or a .toml preset file (see 'hil drive --help')"
    ]
