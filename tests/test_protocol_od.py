"""The shipped EDS: parseable by canopen, complete, consistent with the profile."""

from __future__ import annotations

from pathlib import Path

import canopen
import pytest

from protocols import od
from protocols.codec import encode_value
from protocols.datatypes import DataType
from protocols.od import Access, Index


def test_every_index_constant_is_in_the_eds() -> None:
    dictionary = od.load(5)
    assert {int(i) for i in Index} == set(dictionary.indices)


def test_canopen_parses_the_eds_with_node_id_defaults() -> None:
    parsed = od.load_canopen(5)
    assert isinstance(parsed, canopen.ObjectDictionary)
    assert parsed[0x1000].default == 0x00020192
    assert parsed[0x1014].default == 0x85
    assert parsed[0x1400][1].default == 0x205
    assert parsed[0x1800][1].default == 0x40000185
    with od.eds_path() as path:
        again = canopen.objectdictionary.import_od(str(path), 7)
    assert again[0x1200][2].default == 0x587
    assert od.eds_text().startswith("; Electronic data sheet")


@pytest.mark.parametrize("node_id", [1, 5, 127])
def test_defaults_fit_types_and_limits(node_id: int) -> None:
    for entry in od.load(node_id).entries.values():
        encode_value(entry.data_type, entry.default)
        if isinstance(entry.default, int):
            assert entry.low is None or entry.default >= entry.low, entry
            assert entry.high is None or entry.default <= entry.high, entry


def test_profile_objects() -> None:
    d = od.load(5)
    assert d.entry(Index.DEVICE_TYPE, 0).default == 0x00020192  # CiA 402 servo drive
    assert d.entry(Index.SUPPORTED_DRIVE_MODES, 0).default == 1 << 9  # CST only
    assert isinstance(d.entry(Index.MANUFACTURER_DEVICE_NAME, 0).default, str)
    assert len(str(d.entry(Index.MANUFACTURER_DEVICE_NAME, 0).default)) > 4  # segmented
    types = {
        Index.CONTROLWORD: (DataType.UNSIGNED16, Access.RW),
        Index.STATUSWORD: (DataType.UNSIGNED16, Access.RO),
        Index.MODES_OF_OPERATION: (DataType.INTEGER8, Access.RW),
        Index.MODES_OF_OPERATION_DISPLAY: (DataType.INTEGER8, Access.RO),
        Index.POSITION_ACTUAL_VALUE: (DataType.INTEGER32, Access.RO),
        Index.VELOCITY_ACTUAL_VALUE: (DataType.INTEGER32, Access.RO),
        Index.TARGET_TORQUE: (DataType.INTEGER16, Access.RW),
        Index.MAX_TORQUE: (DataType.UNSIGNED16, Access.RW),
        Index.MOTOR_RATED_TORQUE: (DataType.UNSIGNED32, Access.RO),
        Index.TORQUE_ACTUAL_VALUE: (DataType.INTEGER16, Access.RO),
        Index.QUICK_STOP_OPTION_CODE: (DataType.INTEGER16, Access.RW),
        Index.ERROR_CODE: (DataType.UNSIGNED16, Access.RO),
    }
    for index, (data_type, access) in types.items():
        entry = d.entry(index, 0)
        assert (entry.data_type, entry.access) == (data_type, access), index
    for sub in (1, 2):
        assert d.entry(Index.SOFTWARE_POSITION_LIMIT, sub).data_type is DataType.INTEGER32


def test_default_pdo_mappings() -> None:
    d = od.load(5)

    def mapping(index: int) -> list[int]:
        count = d.entry(index, 0).default
        assert isinstance(count, int)
        return [int(d.entry(index, sub).default) for sub in range(1, count + 1)]

    assert mapping(0x1600) == [0x60400010, 0x60710010]
    assert mapping(0x1A00) == [0x60410010, 0x60640020]
    assert mapping(0x1A01) == [0x606C0020, 0x60770010]
    for index in (0x1601, 0x1602, 0x1603, 0x1A02, 0x1A03):
        assert mapping(index) == []
    assert d.entry(0x1400, 2).default == 255
    assert d.entry(0x1800, 2).default == 1
    assert d.entry(0x1801, 2).default == 1
    for index in (0x1401, 0x1402, 0x1403, 0x1802, 0x1803):
        assert int(d.entry(index, 1).default) & 0x8000_0000  # not valid
    for index in range(0x1600, 0x1604):
        assert d.subindices(index) == tuple(range(9))


def test_node_id_is_checked() -> None:
    with pytest.raises(ValueError):
        od.load(0)
    with pytest.raises(ValueError):
        od.load(128)


def test_dummy_usage_is_read_as_the_dummies_a_mapping_may_carry(tmp_path: Path) -> None:
    """[DummyUsage] Dummy0006=1: data type 0x0006 may pad a PDO; it is no object to serve
    (canopen's parser makes it one at index 0x0006, which is left out of the entries)."""
    assert od.load(1).dummies == frozenset() and not od.load(1).allows_dummy(0x0006)
    eds = tmp_path / "padded.eds"
    text = od.eds_text()
    assert "Dummy0006=0" in text
    eds.write_text(text.replace("Dummy0006=0", "Dummy0006=1"), encoding="ascii")
    dictionary = od.load(1, eds)
    assert dictionary.dummies == frozenset({0x0006}) and dictionary.allows_dummy(0x0006)
    assert not dictionary.has_index(0x0006) and dictionary.unsupported == ()
