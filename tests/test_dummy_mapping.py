"""Dummy entries in a fixed PDO mapping (CiA 301: a static data type's index, sub-index 0 and
the type's length map bytes the receiver ignores), on both ends of the link: the test drive
``tests/data/dummy-map-drive.eds`` is the second emulated drive (fixed-map-drive.eds) with
RPDO1 = controlword, a 16-bit dummy 0x00060010, target torque and TPDO1 = statusword, an 8-bit
dummy 0x00050008, position actual, modes display; its [DummyUsage] allows both. A trial on it
moves the axis exactly as on the plain fixed mapping, the dummy bytes are zeros on the wire, a
dummy the EDS does not allow is refused by the link (one line naming the file) and, in a
writable mapping, by the emulated drive (SDO abort 0x06040041)."""

from __future__ import annotations

import uuid
from dataclasses import replace
from pathlib import Path

import can
import canopen
import numpy as np
import pytest
from click.testing import CliRunner
from test_drive_node_support import NODE_ID, Harness

from hil.cli.main import cli
from hil.link.cia402 import CiA402Link
from hil.link.description import DriveDescription
from hil.link.fixed_pdo import fixed_plan
from hil.link.pdo_plan import PdoObject, mapped_object
from hil.link.port import FramePort
from hil.recording.reader import Recording, read_recording
from hil.trial.runner import run_trial
from hil.trial.spec import load_trial
from kernel.errors import ConfigError
from protocols import od
from protocols.abort_codes import AbortCode
from protocols.cia402 import PowerState

DATA = Path(__file__).resolve().parent / "data"
DUMMY_EDS = DATA / "dummy-map-drive.eds"
DUMMY_PLANT = DATA / "dummy-map-plant.toml"
RPDO1, TPDO1 = 0x200 + NODE_ID, 0x180 + NODE_ID  # of the in-process drive (Harness)
TRIAL_RPDO1, TRIAL_TPDO1 = 0x201, 0x181  # of the trial's drive, node 1


def _trial(plant: str, out: Path) -> Recording:
    """A short lockstep PD trial on ``plant`` (same trial, same seed), read back."""
    spec = replace(
        load_trial("hapticmaster-pd-none"), plant=plant, rate=1600.0, duration=0.15, seed=7
    )
    result = run_trial(spec, output=out)
    assert result.cycles == result.planned_cycles == 240
    return read_recording(out)


def _data(recording: Recording, can_id: int) -> list[bytes]:
    frames = recording.frames
    return [bytes(d) for d, i in zip(frames["data"], frames["id"], strict=True) if i == can_id]


def test_a_trial_through_dummy_entries_moves_the_axis_as_the_plain_fixed_mapping(
    tmp_path: Path,
) -> None:
    """Lockstep over udp_loopback, the drive its own process: every cycle's position, the
    torque the drive applied (the truth's) and the recorded PDO signals are the plain mapping's,
    and the frames are CiA 301's: RPDO1 6 bytes whose dummy bytes 2-3 are zero and whose
    controlword and target torque are the plain RPDO1's; TPDO1 8 bytes, byte 2 the dummy,
    its statusword and position the plain TPDO1's: as canopen's master maps the EDS too."""
    plain = _trial("hapticmaster-z-fixed-map", tmp_path / "plain.mcap")
    padded = _trial(str(DUMMY_PLANT), tmp_path / "padded.mcap")
    assert np.ptp(plain.cycles["position"]) > 1e-3  # the trial moves the axis by millimetres
    np.testing.assert_array_equal(padded.cycles["position"], plain.cycles["position"])
    np.testing.assert_array_equal(padded.truth["commanded_torque"], plain.truth["commanded_torque"])
    assert np.max(np.abs(plain.truth["commanded_torque"])) > 0.01  # [N m]: torque arrived
    for signal in ("position_raw", "velocity_raw", "statusword", "target_torque_raw"):
        np.testing.assert_array_equal(padded.pdo[signal], plain.pdo[signal])

    # the frames as canopen's master reads the test EDS (its PDO maps from the dictionary)
    rpdo, tpdo = _canopen_maps()
    sent, plain_sent = _data(padded, TRIAL_RPDO1), _data(plain, TRIAL_RPDO1)
    assert len(sent) == len(plain_sent) > 240
    assert {len(d) for d in sent} == {rpdo.length // 8} == {6}
    assert {d[2:4] for d in sent} == {b"\0\0"}  # the dummy's bytes
    for data, plain_data in zip(sent, plain_sent, strict=True):  # plain: cw, torque, mode 10
        rpdo["Controlword"].raw = int.from_bytes(plain_data[:2], "little")
        rpdo["Target torque"].raw = int.from_bytes(plain_data[2:4], "little", signed=True)
        assert bytes(rpdo.data) == data
    assert any(d[4:6] != b"\0\0" for d in sent)  # a torque other than zero went out
    feedback, plain_feedback = _data(padded, TRIAL_TPDO1), _data(plain, TRIAL_TPDO1)
    assert len(feedback) == len(plain_feedback) == 240
    assert {len(d) for d in feedback} == {tpdo.length // 8} == {8}
    assert {d[2] for d in feedback} == {0}
    for data, plain_data in zip(feedback, plain_feedback, strict=True):  # plain: sw, pos, mode
        tpdo.on_message(tpdo.cob_id, bytearray(data), 0.0)
        assert tpdo["Statusword"].raw == int.from_bytes(plain_data[:2], "little")
        assert tpdo["Position actual value"].raw == int.from_bytes(
            plain_data[2:6], "little", signed=True
        )


def _canopen_maps() -> tuple[canopen.pdo.PdoMap, canopen.pdo.PdoMap]:
    """RPDO1 and TPDO1 of the test EDS as canopen's master maps them (from the dictionary)."""
    node = canopen.Network().add_node(1, str(DUMMY_EDS))
    node.rpdo.read(from_od=True)
    node.tpdo.read(from_od=True)
    assert [v.name for v in node.rpdo[1].map] == ["Controlword", "Dummy0006", "Target torque"]
    return node.rpdo[1], node.tpdo[1]


def _with(text: str, old: str, new: str) -> str:
    assert old in text
    return text.replace(old, new)


@pytest.mark.parametrize(
    ("change", "entry", "words"),
    [
        (("Dummy0006=1", "Dummy0006=0"), "RPDO1 mapping entry 2",
         "a dummy the EDS's [DummyUsage] allows (Dummy0006 is not 1); it maps 0x00060010"),
        (("DefaultValue=0x00050008", "DefaultValue=0x00050010"), "TPDO1 mapping entry 2",
         "a dummy of a whole-byte data type 0x0002-0x0007, sub-index 0 and its length"),
        (("DefaultValue=0x00060010", "DefaultValue=0x00010001"), "RPDO1 mapping entry 2",
         "a dummy of a whole-byte data type"),
        (("DefaultValue=0x00060010", "DefaultValue=0x00060110"), "RPDO1 mapping entry 2",
         "a dummy of a whole-byte data type 0x0002-0x0007, sub-index 0 and its length "
         "(0x00060010: 16 bits); it maps 0x00060110"),
        (("DefaultValue=0x60640020", "DefaultValue=0x60640010"), "TPDO1 mapping entry 3",
         "the object's own length (32 bits); it maps 0x60640010"),
        (("DefaultValue=0x60610008", "DefaultValue=0x10080040"), "TPDO1 mapping 0x1008:00",
         "PDO-mappable; Manufacturer device name is not"),
    ],
)  # fmt: skip
def test_the_link_refuses_a_mapping_entry_it_cannot_take_naming_the_file(
    tmp_path: Path, change: tuple[str, str], entry: str, words: str
) -> None:
    eds = tmp_path / "vendor.eds"
    eds.write_text(_with(DUMMY_EDS.read_text(encoding="ascii"), *change), encoding="ascii")
    description = DriveDescription(
        source=str(tmp_path / "drive.toml"), eds=eds, node_id=NODE_ID, rated_torque=0.272,
        counts_per_rev=4096, feed_per_rev=0.0102,
    )  # fmt: skip
    channel = f"dummy-{uuid.uuid4().hex[:8]}"
    with can.Bus(interface="virtual", channel=channel) as bus, pytest.raises(ConfigError) as err:
        CiA402Link(FramePort(bus), NODE_ID, description=description)
    message = str(err.value)
    assert "\n" not in message and message.startswith(f"vendor.eds: '{entry}': {words}")
    assert fixed_plan(od.load(NODE_ID, DUMMY_EDS), DUMMY_EDS.name).rpdos[0].number == 1


def test_hil_run_on_a_drive_whose_eds_disallows_its_dummy_says_so_in_one_line(
    tmp_path: Path,
) -> None:
    """The trial's plant served by that drive: ``hil run`` exits 1 with the one line naming
    the EDS before any process starts, and writes no recording."""
    eds = tmp_path / "vendor.eds"
    text = DUMMY_EDS.read_text(encoding="ascii")
    eds.write_text(_with(text, "Dummy0005=1", "Dummy0005=0"), encoding="ascii")
    plant = tmp_path / "plant.toml"
    plant.write_text(
        _with(DUMMY_PLANT.read_text(encoding="utf-8"), "dummy-map-drive.eds", "vendor.eds"),
        encoding="utf-8",
    )
    out = tmp_path / "x.mcap"
    args = ["run", "hapticmaster-pd-none", "--plant", str(plant), "--out", str(out)]
    result = CliRunner().invoke(cli, args)
    assert result.exit_code == 1, result.output
    (line,) = result.output.strip().splitlines()
    assert "vendor.eds: 'TPDO1 mapping entry 2': a dummy the EDS's [DummyUsage] allows" in line
    assert not out.exists()


def _rpdo2_mapping(h: Harness, entry: int) -> list[tuple[int, str]]:
    """RPDO2 made invalid, its mapping emptied, ``entry`` written to 0x1601:1: the answer."""
    assert h.write(0x1401, 1, 0x80000300 + NODE_ID, 4)[0][1].startswith("60")
    assert h.write(0x1601, 0, 0, 1)[0][1].startswith("60")
    return h.write(0x1601, 1, entry, 4)


def test_the_drive_refuses_a_dummy_its_dummy_usage_does_not_allow_and_keeps_running(
    tmp_path: Path,
) -> None:
    """The shipped drive (writable mappings, [DummyUsage] all 0) answers 0x06040041 to a
    dummy entry and stays in OPERATION ENABLED, its RPDO1 still applied; the same drive with
    Dummy0006=1 takes 0x00060010 and then skips those two bytes of RPDO2."""
    h = Harness()
    answer = _rpdo2_mapping(h, 0x00060010)
    assert answer == [(0x580 + NODE_ID, "80 01 16 01 41 00 04 06")]  # abort 0x06040041
    assert AbortCode.OBJECT_CANNOT_BE_MAPPED == 0x06040041
    h.start()
    h.enable_cst()
    h.send(RPDO1, (0x0F).to_bytes(2, "little") + (250).to_bytes(2, "little", signed=True))
    h.sync()
    assert h.node.power_state is PowerState.OPERATION_ENABLED
    assert h.node.value(0x6071) == 250

    allowing = tmp_path / "drive.eds"
    allowing.write_text(_with(od.eds_text(), "Dummy0006=0", "Dummy0006=1"), encoding="ascii")
    h = Harness(eds=allowing)
    assert _rpdo2_mapping(h, 0x00060010)[0][1].startswith("60")
    assert h.write(0x1601, 2, 0x60710010, 4)[0][1].startswith("60")
    assert h.write(0x1601, 0, 2, 1)[0][1].startswith("60")
    refused = _rpdo2_mapping(h, 0x00050008)  # Dummy0005 is still 0
    assert refused[0][1].startswith("80 01 16 01 41 00 04 06")
    for other in (0x00060110, 0x00060008):  # an allowed dummy at sub-index 1, of 8 bits
        assert _rpdo2_mapping(h, other)[0][1].startswith("80 01 16 01 41 00 04 06")
    assert _rpdo2_mapping(h, 0x00060010)[0][1].startswith("60")
    h.write(0x1601, 2, 0x60710010, 4)
    h.write(0x1601, 0, 2, 1)
    h.write(0x1401, 2, 255, 1)  # applied on reception
    assert h.write(0x1401, 1, 0x300 + NODE_ID, 4)[0][1].startswith("60")
    h.start()
    h.enable_cst()
    h.send(0x300 + NODE_ID, bytes((0xFF, 0xFF)) + (-321).to_bytes(2, "little", signed=True))
    assert h.node.power_state is PowerState.OPERATION_ENABLED
    assert h.node.value(0x6071) == -321


def test_the_emulated_drive_skips_and_zeroes_the_dummies_of_its_fixed_mapping() -> None:
    """The test drive on its own (no link): RPDO1's bytes 2-3 are not looked at (0xFFFF there
    changes nothing), TPDO1 sends a zero byte where its dummy is."""
    h = Harness(eds=DUMMY_EDS)
    h.start()
    h.enable_cst()
    h.send(RPDO1, (0x0F).to_bytes(2, "little") + b"\xff\xff" + (123).to_bytes(2, "little"))
    out = h.sync()
    assert h.node.value(0x6071) == 123 and h.node.power_state is PowerState.OPERATION_ENABLED
    (tpdo1,) = [bytes.fromhex(d) for i, d in out if i == TPDO1]
    assert len(tpdo1) == 8 and tpdo1[2] == 0
    assert int.from_bytes(tpdo1[:2], "little") == h.node.statusword
    assert int.from_bytes(tpdo1[3:7], "little", signed=True) == h.node.value(0x6064)
    assert tpdo1[7] == 10  # modes of operation display: cyclic synchronous torque


def test_the_emulated_drive_refuses_an_eds_whose_default_mapping_it_cannot_map(
    tmp_path: Path,
) -> None:
    """An EDS whose valid TPDO1 maps a dummy its [DummyUsage] does not allow: the drive does
    not start (before, it left the entry out and sent a 7-byte TPDO1 for the EDS's 8), the one
    line naming the EDS, the entry and what it maps; the same EDS allowing it starts."""
    eds = tmp_path / "vendor.eds"
    eds.write_text(
        _with(DUMMY_EDS.read_text(encoding="ascii"), "Dummy0005=1", "Dummy0005=0"),
        encoding="ascii",
    )
    with pytest.raises(ConfigError) as err:
        Harness(eds=eds)
    message = str(err.value)
    assert "\n" not in message and message.startswith(f"{eds}: '0x1A00:02': ")
    assert "TPDO1" in message and "0x00050008" in message
    assert Harness(eds=DUMMY_EDS).node.power_state is PowerState.SWITCH_ON_DISABLED


def test_one_rule_decides_a_dummy_for_the_link_the_plan_and_the_drive() -> None:
    """ObjectDictionary.dummy_refusal is the CiA 301 rule all three ends apply: the test EDS
    allows 0x0005 and 0x0006 (8 and 16 bits at sub-index 0), the shipped one none; BOOLEAN
    (1 bit), another length and another sub-index are no dummy the bench maps."""
    allowing, shipped = od.load(NODE_ID, DUMMY_EDS), od.load(NODE_ID)
    assert allowing.dummy_refusal(0x0006, 0, 16) == allowing.dummy_refusal(0x0005, 0, 8) == ""
    assert shipped.dummy_refusal(0x0006, 0, 16) == (
        "a dummy the EDS's [DummyUsage] allows (Dummy0006 is not 1)"
    )
    for index, subindex, bits in ((0x0001, 0, 1), (0x0006, 0, 8), (0x0006, 1, 16)):
        assert allowing.dummy_refusal(index, subindex, bits).startswith("a dummy of a whole-byte")
    plan_entry = mapped_object(allowing, PdoObject(0x0006))
    assert (plan_entry.bit_length, plan_entry.is_dummy) == (16, True)
    with pytest.raises(ConfigError, match=r"Dummy0006 is not 1"):
        mapped_object(shipped, PdoObject(0x0006))
    with pytest.raises(ConfigError, match="a dummy of a whole-byte data type"):
        mapped_object(allowing, PdoObject(0x0001))
