"""Commissioning a drive from its EDS, against the bench's second emulated drive (its own
process, ``hil drive --plant hapticmaster-z-fixed-map``, over udp_loopback): a fixed PDO
mapping, no manufacturer objects, no feed constant, 272 mN m and 4096 counts/rev where the
shipped drive has 136 mN m and 2000. ``hil scan`` finds it without changing it, ``hil check``
compares it with its description without enabling it, ``hil run --drive`` runs a trial on it
that moves the axis as the same trial moves it on the shipped drive, and canopen's master reads
its dictionary from the EDS."""

from __future__ import annotations

import json
import uuid
from collections.abc import Iterator
from dataclasses import replace
from pathlib import Path

import can
import canopen
import numpy as np
import pytest
from click.testing import CliRunner

from hil.bus import BusConfig
from hil.cli.main import cli
from hil.commission.check import TimingReport, check_drive
from hil.commission.scan import describe, scan
from hil.link.cia402 import CiA402Link
from hil.link.description import load_description
from hil.link.fixed_pdo import fixed_plan, mapping_is_fixed
from hil.link.port import FramePort
from hil.recording.reader import read_recording
from hil.trial.direct import run_direct
from hil.trial.prepare import prepare_trial
from hil.trial.spec import load_trial
from kernel.errors import ConfigError, LinkError
from protocols import od
from tests.bench_support import drive_process

ROOT = Path(__file__).resolve().parent.parent
DESCRIPTION = ROOT / "docs" / "drives" / "fixed-map-drive.toml"
EDS = od.shipped_drive_eds("fixed-map-drive.eds")
NODE_ID = 1
SDO_DOWNLOAD_COMMANDS = (0x20, 0x21, 0x22, 0x23, 0x27, 0x2B, 0x2F)
"""Initiate download requests (CiA 301 ccs 1), all sizes."""


@pytest.fixture(scope="module")
def second_drive() -> Iterator[BusConfig]:
    """The second emulated drive as its own process on a bus of its own."""
    config = BusConfig.for_trial()
    with drive_process(config, "hapticmaster-z-fixed-map", node_id=NODE_ID):
        yield config


def _bus_args(config: BusConfig) -> list[str]:
    return ["-i", config.interface, "-c", config.channel, "--port", str(config.port)]


def _downloads(frames: list[can.Message]) -> set[tuple[int, int]]:
    """(index, subindex) of every SDO download the master sent."""
    return {
        (m.data[1] | m.data[2] << 8, m.data[3])
        for m in frames
        if 0x601 <= m.arbitration_id <= 0x67F and m.data[0] in SDO_DOWNLOAD_COMMANDS
    }


def test_scan_finds_the_drive_and_sends_nothing_that_changes_a_node(
    second_drive: BusConfig,
) -> None:
    sent: list[can.Message] = []
    with second_drive.open() as bus:
        port = FramePort(bus, tap=lambda msg, own: sent.append(msg) if own else None)
        (node,) = scan(port, listen=0.1, timeout=0.1)
    assert node.node_id == NODE_ID and node.is_drive
    assert (node.rated_torque_mnm, node.encoder_increments, node.encoder_revolutions) == (
        272, 4096, 1,
    )  # fmt: skip
    assert node.feed_um is None and node.product_code == 0xB02
    assert node.supported_modes == 1 << 9 and node.power_state == "SWITCH_ON_DISABLED"
    assert node.name == "Emulated CiA 402 drive, fixed PDO mapping"
    # uploads only (initiate 0x40, segments 0x60/0x70; an abort 0x80 if a loaded host let an
    # answer time out): no NMT, SYNC, PDO or download
    assert {m.arbitration_id for m in sent} == set(range(0x601, 0x680))
    assert {m.data[0] for m in sent} <= {0x40, 0x60, 0x70, 0x80}
    result = CliRunner().invoke(cli, ["scan", "--json", "--listen", "0", *_bus_args(second_drive)])
    assert result.exit_code == 0, result.output
    (shown,) = json.loads(result.output)
    assert shown["rated_torque_mnm"] == 272 and shown["power_state"] == "SWITCH_ON_DISABLED"


def test_check_compares_with_the_description_and_never_enables(
    second_drive: BusConfig, tmp_path: Path
) -> None:
    description = load_description(DESCRIPTION)
    sent: list[can.Message] = []
    with second_drive.open() as bus:
        port = FramePort(bus, tap=lambda msg, own: sent.append(msg) if own else None)
        report = check_drive(port, description, rate=200.0, duration=0.25)
    assert report.timing is not None and report.timing.cycles == 50
    assert all(f.ok for f in report.findings if f.item != "cycle timing"), report.findings
    assert report.ok == report.timing.ok  # the host's timing decides, nothing else fails
    written = _downloads(sent)
    dictionary = description.dictionary()
    assert written and written <= set(dictionary)  # only objects the EDS has
    assert not any(0x2000 <= index < 0x6000 for index, _ in written)
    assert (0x6040, 0) not in written  # no controlword: never enabled
    assert (0x1400, 5) in written  # its dead-master monitor instead of a SYNC-loss object
    assert not any(0x1600 <= index < 0x1604 or 0x1A00 <= index < 0x1A04 for index, _ in written)
    assert not any(0x200 < m.arbitration_id < 0x580 for m in sent)  # no PDO sent
    # the TPDO COB-IDs keep the EDS's bit 30 (no RTR): a drive without RTR refuses it cleared
    cob_ids = [
        int.from_bytes(m.data[4:8], "little")
        for m in sent
        if 0x601 <= m.arbitration_id <= 0x67F and m.data[0] == 0x23
        and 0x1800 <= m.data[1] | m.data[2] << 8 < 0x1804 and m.data[3] == 1
    ]  # fmt: skip
    assert cob_ids and all(cob & 1 << 30 for cob in cob_ids), [f"{c:08X}" for c in cob_ids]

    wrong = tmp_path / "wrong.toml"
    text = DESCRIPTION.read_text(encoding="utf-8").replace(
        "rated_torque = 0.272", "rated_torque = 0.136"
    )
    wrong.write_text(
        text.replace('eds = "fixed-map-drive.eds"', f'eds = "{EDS}"'), encoding="utf-8"
    )
    result = CliRunner().invoke(
        cli, ["check", "--drive", str(wrong), "--rate", "200", *_bus_args(second_drive)]
    )
    assert result.exit_code == 1
    assert "FAIL rated torque 0x6076 272 mN m, described 136 mN m" in result.output
    assert "the drive was not enabled" in result.output


def test_the_timing_verdict() -> None:
    period = 0.002
    held = TimingReport(4, 0, (0.0005, 0.0006, 0.0004, 0.0019), period)
    assert held.ok and held.percentile(50) == 0.0005
    assert not replace(held, lost=1).ok  # a cycle without feedback is a cycle commanded blind
    assert not replace(held, round_trips=(0.0005, 0.0021)).ok  # slower than the period
    assert "cycle timing: 4 SYNCs at 500 Hz: 0 without all TPDOs" in held.finding().text


def test_a_trial_on_the_second_drive_moves_the_axis_as_on_the_shipped_one(
    second_drive: BusConfig, tmp_path: Path
) -> None:
    """Same plant, same trial: a link that took the other rated torque, encoder resolution or
    lead wrong would apply another force and the axis would move otherwise (by millimetres)."""
    out = tmp_path / "second.mcap"
    args = ["run", "hapticmaster-pd-none", "--drive", str(DESCRIPTION), "--rate", "1600",
            "--duration", "0.2", "--out", str(out), *_bus_args(second_drive)]  # fmt: skip
    result = CliRunner().invoke(cli, args)
    assert result.exit_code == 0, result.output
    shipped = replace(load_trial("hapticmaster-pd-none"), rate=1600.0, duration=0.2)
    reference = tmp_path / "shipped.mcap"
    run_direct(prepare_trial(shipped, output=reference), record=True)
    a, b = read_recording(out).cycles, read_recording(reference).cycles
    assert len(a) == len(b) == 320
    travel = np.ptp(b["position"])
    assert travel > 1e-3  # the trial moves the axis by millimetres
    count = 0.0102 / 2000  # the shipped drive's coarser count
    assert np.max(np.abs(a["position"] - b["position"])) < 3 * count
    assert read_recording(out).metadata["plant"]["drive_description"] == str(DESCRIPTION)

    # polarity -1: the drive turns the other way, the bench sees the same motion (the friction
    # of the other direction differs by 2 %) and the drive's own counts are its negative
    mirrored = tmp_path / "mirrored.toml"
    text = DESCRIPTION.read_text(encoding="utf-8").replace("polarity = 1", "polarity = -1")
    mirrored.write_text(text.replace('eds = "fixed-map-drive.eds"', f'eds = "{EDS}"'), "utf-8")
    out_mirrored = tmp_path / "mirrored.mcap"
    args[args.index(str(DESCRIPTION))] = str(mirrored)
    args[args.index(str(out))] = str(out_mirrored)
    fresh = BusConfig.for_trial()  # a drive of its own: the first trial left the axis moved
    args[-1] = str(fresh.port)
    with drive_process(fresh, "hapticmaster-z-fixed-map", node_id=NODE_ID):
        result = CliRunner().invoke(cli, args)
    assert result.exit_code == 0, result.output
    m = read_recording(out_mirrored)
    assert np.max(np.abs(m.cycles["position"] - b["position"])) < 0.02 * travel
    drive_position = m.pdo["position_raw"][-1] * 0.0102 / 4096  # the drive's own view
    assert abs(drive_position) > 0.5 * travel
    assert abs(drive_position + m.cycles["position"][-1]) < 3 * 0.0102 / 4096


def test_polarity_minus_one_mirrors_the_position_limits_on_the_drive(
    second_drive: BusConfig, tmp_path: Path
) -> None:
    """The description's and the trial's limits are the bench's [m at the nut]: with the
    drive turning the other way, its own 0x607D low is the bench's high, negated."""
    mirrored = tmp_path / "mirrored.toml"
    text = DESCRIPTION.read_text(encoding="utf-8").replace("polarity = 1", "polarity = -1")
    mirrored.write_text(text.replace('eds = "fixed-map-drive.eds"', f'eds = "{EDS}"'), "utf-8")
    description = load_description(mirrored)
    assert description.position_limits == (-0.10, 0.15)
    counts_per_metre = 4096 / 0.0102
    with second_drive.open() as bus:
        link = CiA402Link(FramePort(bus), NODE_ID, description=description)
        link.connect()
        link.configure(1.0 / 200.0, (-0.08, 0.20))  # the trial's: narrower below only
        low, high = (link.sdo.read_int(0x607D, sub) for sub in (1, 2))
        link.disable()
    assert (low, high) == (round(-0.15 * counts_per_metre), round(0.08 * counts_per_metre))


def test_canopen_reads_the_second_drive_from_its_eds(second_drive: BusConfig) -> None:
    bus = second_drive.open()
    network = canopen.Network(bus)
    try:
        drive = canopen.BaseNode402(NODE_ID, str(EDS))
        network.add_node(drive)
        network.connect()
        assert 0x2000 not in drive.object_dictionary and 0x6092 not in drive.object_dictionary
        assert drive.sdo[0x6076].raw == 272 and drive.sdo[0x608F][1].raw == 4096
        drive.tpdo.read()
        assert [v.name for v in drive.tpdo[1].map] == [
            "Statusword", "Position actual value", "Modes of operation display",
        ]  # fmt: skip
        drive.rpdo.read()
        assert [v.index for v in drive.rpdo[1].map] == [0x6040, 0x6071, 0x6060]
        with pytest.raises(canopen.SdoAbortedError) as aborted:
            drive.sdo.download(0x1A00, 1, (0x606C0020).to_bytes(4, "little"))
        assert aborted.value.code == 0x06010002  # the mapping is fixed: read only
    finally:
        network.disconnect()


def test_an_emulated_trial_on_the_second_drive_reads_it_as_described(tmp_path: Path) -> None:
    """Without --drive, a plant whose preset names its drive's EDS gives the link that EDS,
    its fixed PDOs and the plant's units (the bus-load check sizes the fixed PDOs)."""
    spec = replace(
        load_trial("hapticmaster-pd-none"), plant="hapticmaster-z-fixed-map", rate=1600.0
    )
    trial = prepare_trial(spec, output=tmp_path / "x.mcap")
    assert trial.pdo.name == "fixed" and trial.description is not None
    assert (trial.description.counts_per_rev, trial.description.rated_torque) == (4096, 0.272)
    assert trial.description.sync_loss_limit is None


def test_a_fixed_mapping_without_what_the_bench_needs_is_refused(tmp_path: Path) -> None:
    assert mapping_is_fixed(od.load(NODE_ID, EDS)) and not mapping_is_fixed(od.load(NODE_ID))
    plan = fixed_plan(od.load(NODE_ID, EDS), EDS.name)
    assert [s.number for s in plan.tpdos] == [1, 2] and [s.number for s in plan.rpdos] == [1]
    text = EDS.read_text(encoding="ascii")
    lacking = tmp_path / "lacking.eds"
    lacking.write_text(
        text.replace("DefaultValue=0x606C0020", "DefaultValue=0x60740010"), encoding="ascii"
    )
    with pytest.raises(
        ConfigError, match=r"lacking\.eds: 'PDO mapping': .* lacks velocity actual 0x606C"
    ):
        fixed_plan(od.load(NODE_ID, lacking), lacking.name)
    # a DCF: its ParameterValue is what the drive is configured with (here: TPDO2 switched off)
    dcf = tmp_path / "configured.dcf"
    section = "[1801sub1]\nParameterName=COB-ID used by TPDO\nObjectType=0x7\nDataType=0x0007\n"
    assert section in text
    dcf.write_text(
        text.replace(section, section + "ParameterValue=$NODEID+0xC0000280\n"), encoding="ascii"
    )
    with pytest.raises(ConfigError, match=r"configured\.dcf: 'PDO mapping': .* lacks velocity"):
        fixed_plan(od.load(NODE_ID, dcf), dcf.name)


@pytest.mark.parametrize(
    ("change", "key", "words"),
    [
        (("polarity = 1", "polarity = 0"), "units.polarity", "1 or -1, got 0"),
        (("counts_per_rev = 4096", "counts = 4096"), "units.counts_per_rev", "missing"),
        (("[limits]", '[manufacturer]\nsync_loss_limit = "0x2000"\n[limits]'),
         "manufacturer.sync_loss_limit", "an object of the drive's EDS; it has no 0x2000:00"),
        (("[limits]", '[manufacturer.write]\n"0x6040" = 15\n[limits]'),
         "manufacturer.write.0x6040", "a manufacturer object 0x2000-0x5FFF, got 0x6040:00"),
        (('eds = "fixed-map-drive.eds"', 'eds = "vendor.eds"'), "eds", "vendor.eds is not there"),
    ],
)  # fmt: skip
def test_a_bad_description_is_named_by_file_and_key(
    tmp_path: Path, change: tuple[str, str], key: str, words: str
) -> None:
    path = tmp_path / "drive.toml"
    path.write_text(DESCRIPTION.read_text(encoding="utf-8").replace(*change), encoding="utf-8")
    with pytest.raises(ConfigError) as err:
        load_description(path)
    assert (err.value.source, err.value.key) == (str(path), key)
    assert words in err.value.expected


def test_scan_says_what_a_node_refused_and_goes_on() -> None:
    """A real drive may abort an upload with another code than "no such object" (here 0x6092
    with 0x08000020, "cannot be transferred: local control"): the scan reports it for that
    object and reads the rest, and finds the node that sent no boot-up nor heartbeat."""
    channel = f"scan-{uuid.uuid4().hex[:8]}"
    node = 5
    answers = {
        (0x1000, 0): (0x00020192).to_bytes(4, "little"),
        (0x6076, 0): (272).to_bytes(4, "little"),
    }

    with (
        can.Bus(interface="virtual", channel=channel, receive_own_messages=False) as bus,
        can.Bus(interface="virtual", channel=channel, receive_own_messages=False) as node_bus,
    ):

        def answer(msg: can.Message) -> None:
            if msg.arbitration_id != 0x600 + node or msg.data[0] != 0x40:
                return
            index, sub = msg.data[1] | msg.data[2] << 8, msg.data[3]
            code = 0x08000020 if index == 0x6092 else 0x06020000
            if (index, sub) in answers:
                data = bytes([0x43, *msg.data[1:4]]) + answers[index, sub]
            else:
                data = bytes([0x80, *msg.data[1:4]]) + code.to_bytes(4, "little")
            node_bus.send(can.Message(arbitration_id=0x580 + node, data=data, is_extended_id=False))

        notifier = can.Notifier(node_bus, [answer], timeout=0.05)
        try:
            (report,) = scan(FramePort(bus), listen=0.0, timeout=0.1)
        finally:
            notifier.stop()
    assert (report.node_id, report.device_type, report.nmt_state) == (node, 0x00020192, None)
    assert report.is_drive and report.rated_torque_mnm == 272 and report.feed_um is None
    assert [r.split(": ")[0] for r in report.refused] == ["0x6092:01", "0x6092:02"]
    assert all("SDO abort 0x08000020" in r for r in report.refused)
    lines = describe(report)
    assert "  refused       0x6092:01: SDO abort 0x08000020 at 0x6092:01" in lines


def test_without_a_description_a_foreign_drive_is_refused_before_any_write(
    second_drive: BusConfig,
) -> None:
    """The link without a description takes the drive for the bench's own (the shipped EDS and
    its manufacturer object 0x2000, written at configure): another drive (here product 0xB02,
    not 0x402) is refused at connect, naming --drive, with nothing downloaded."""
    sent: list[can.Message] = []
    with second_drive.open() as bus:
        port = FramePort(bus, tap=lambda msg, own: sent.append(msg) if own else None)
        link = CiA402Link(port, NODE_ID, lead=0.0102)
        foreign = r"0x00000B02 is not the bench's emulated drive.*--drive"
        with pytest.raises(LinkError, match=foreign):
            link.connect()
    assert not _downloads(sent)


def test_an_eds_lacking_what_the_plan_maps_is_named_by_its_file(tmp_path: Path) -> None:
    """A description whose EDS has no controlword 0x6040 (a vendor file cut short): the error
    names that EDS and the object, before any frame."""
    eds = tmp_path / "vendor.eds"
    text = od.eds_text()
    eds.write_text(text[: text.index("[6040]")] + text[text.index("[6041]") :], encoding="ascii")
    description = tmp_path / "drive.toml"
    source = (ROOT / "docs" / "drives" / "emulated-drive.toml").read_text(encoding="utf-8")
    description.write_text(source.replace('eds = "drive.eds"', 'eds = "vendor.eds"'), "utf-8")
    loaded = load_description(description)
    channel = f"eds-{uuid.uuid4().hex[:8]}"
    with can.Bus(interface="virtual", channel=channel) as bus, pytest.raises(ConfigError) as err:
        CiA402Link(FramePort(bus), 1, description=loaded)
    assert (err.value.source, err.value.key) == (str(eds), "0x6040:00")
