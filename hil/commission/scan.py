"""``hil scan``: the CANopen nodes on a bus and what they say they are, read without changing
any node's state (no NMT command, no SDO download).

Discovery the CANopen way: listen for a while to what the nodes send on their own (boot-up and
heartbeat, 0x700 + id: the NMT state), then ask every node id 1..127 at once for its device
type 0x1000 by SDO upload (0x600 + id) and take the answers (0x580 + id) that come within the
timeout; a node whose answer is an abort is there too. Each node found is then read object by
object: device name 0x1008, identity 0x1018, supported modes 0x6502, motor rated torque 0x6076,
encoder resolution 0x608F, feed constant 0x6092, statusword 0x6041, position actual 0x6064,
modes display 0x6061 (an object the node does not have is reported absent). The data types
are the standard's (CiA 301, CiA 402): a node's own EDS is not needed to find it.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import can

from hil.bus import BusConfig
from hil.link.port import FramePort
from hil.link.sdo_client import SdoClient
from kernel.errors import LinkError, LinkTimeoutError
from protocols import codec
from protocols.abort_codes import AbortCode
from protocols.cia402 import PowerState, SupportedDriveModes
from protocols.datatypes import DataType, Value
from protocols.errors import DecodeError, SdoAbortError
from protocols.od import Index

__all__ = ["NodeReport", "describe", "scan", "scan_bus"]

NODE_IDS = range(1, 128)
PROBE_SPACING = 0.0005
"""[s] between two probes (127 probes: about 0.07 s, 1 % of a 1 Mbit/s bus)."""
PROBE_RETRY = 0.005
"""[s] before a probe the interface refused (its queue full) is sent again, once."""
_ABSENT = (AbortCode.OBJECT_DOES_NOT_EXIST, AbortCode.SUBINDEX_DOES_NOT_EXIST)
_OBJECTS: dict[str, tuple[int, int, DataType]] = {
    "name": (Index.MANUFACTURER_DEVICE_NAME, 0, DataType.VISIBLE_STRING),
    "vendor_id": (Index.IDENTITY, 1, DataType.UNSIGNED32),
    "product_code": (Index.IDENTITY, 2, DataType.UNSIGNED32),
    "revision": (Index.IDENTITY, 3, DataType.UNSIGNED32),
    "serial": (Index.IDENTITY, 4, DataType.UNSIGNED32),
    "supported_modes": (Index.SUPPORTED_DRIVE_MODES, 0, DataType.UNSIGNED32),
    "rated_torque_mnm": (Index.MOTOR_RATED_TORQUE, 0, DataType.UNSIGNED32),
    "encoder_increments": (Index.POSITION_ENCODER_RESOLUTION, 1, DataType.UNSIGNED32),
    "encoder_revolutions": (Index.POSITION_ENCODER_RESOLUTION, 2, DataType.UNSIGNED32),
    "feed_um": (Index.FEED_CONSTANT, 1, DataType.UNSIGNED32),
    "feed_revolutions": (Index.FEED_CONSTANT, 2, DataType.UNSIGNED32),
    "statusword": (Index.STATUSWORD, 0, DataType.UNSIGNED16),
    "position_counts": (Index.POSITION_ACTUAL_VALUE, 0, DataType.INTEGER32),
    "mode_display": (Index.MODES_OF_OPERATION_DISPLAY, 0, DataType.INTEGER8),
    "heartbeat_ms": (Index.PRODUCER_HEARTBEAT_TIME, 0, DataType.UNSIGNED16),
}
"""What is read of each node found: field -> (index, subindex, the standard's data type)."""


@dataclass(frozen=True)
class NodeReport:
    """One node as it answered; None: the object is absent (or the node did not answer)."""

    node_id: int
    device_type: int | None
    nmt_state: str | None
    """From its heartbeat or boot-up heard while listening; None: it sent none."""
    name: str | None = None
    vendor_id: int | None = None
    product_code: int | None = None
    revision: int | None = None
    serial: int | None = None
    supported_modes: int | None = None
    rated_torque_mnm: int | None = None
    encoder_increments: int | None = None
    encoder_revolutions: int | None = None
    feed_um: int | None = None
    feed_revolutions: int | None = None
    statusword: int | None = None
    position_counts: int | None = None
    mode_display: int | None = None
    heartbeat_ms: int | None = None
    unanswered: tuple[str, ...] = ()
    """Objects the node did not answer for within the timeout."""
    refused: tuple[str, ...] = ()
    """Objects the node answered with an abort other than "no such object", or with data
    their standard type cannot hold: ``0x6092:01: SDO abort 0x08000020 ...``."""

    @property
    def is_drive(self) -> bool:
        """True for a CiA 402 device (device type profile 402)."""
        return self.device_type is not None and self.device_type & 0xFFFF == 402

    @property
    def power_state(self) -> str | None:
        """The CiA 402 power state its statusword codes."""
        if self.statusword is None:
            return None
        try:
            return PowerState.from_statusword(self.statusword).name
        except DecodeError:
            return f"unknown (statusword 0x{self.statusword:04X})"

    def to_json(self) -> dict[str, object]:
        """Every field, and the derived power state and drive flag."""
        out: dict[str, object] = asdict(self)
        out["unanswered"] = list(self.unanswered)
        out["refused"] = list(self.refused)
        out["power_state"] = self.power_state
        out["is_drive"] = self.is_drive
        return out


class _Listener:
    """What the nodes send on their own (0x700 + id) and the SDO answers of the probe."""

    def __init__(self, port: FramePort) -> None:
        self.states: dict[int, str] = {}
        self.answered: dict[int, bytes] = {}
        for node in NODE_IDS:
            port.subscribe(codec.cob_id(codec.Function.HEARTBEAT, node), self._heartbeat)
            port.subscribe(codec.cob_id(codec.Function.SDO_TX, node), self._sdo)

    def _heartbeat(self, msg: can.Message) -> None:
        try:
            state = codec.decode_heartbeat(bytes(msg.data))
        except DecodeError:
            return
        node = msg.arbitration_id - 0x700
        if state is codec.NmtState.BOOT_UP:  # it enters pre-operational by itself
            self.states[node] = "PRE_OPERATIONAL (boot-up heard)"
        else:
            self.states[node] = state.name

    def _sdo(self, msg: can.Message) -> None:
        self.answered.setdefault(msg.arbitration_id - 0x580, bytes(msg.data))


def scan(
    port: FramePort, *, listen: float = 0.3, timeout: float = 0.1, sdo_timeout: float = 0.3
) -> list[NodeReport]:
    """Every node on ``port``'s bus, by node id: heard for ``listen`` [s], probed at once with
    an SDO upload of 0x1000 answered within ``timeout`` [s], then read object by object (each
    answer awaited ``sdo_timeout`` [s])."""
    listener = _Listener(port)
    port.wait_for(lambda: False, listen)
    probe = codec.encode_sdo_request(codec.InitiateUploadRequest(Index.DEVICE_TYPE, 0))
    for node in NODE_IDS:  # paced: a CAN interface's transmit queue is short (socketcan: 10)
        can_id = codec.cob_id(codec.Function.SDO_RX, node)
        if not port.send(can_id, probe):
            port.wait_for(lambda: False, PROBE_RETRY)
            port.send(can_id, probe)
        port.wait_for(lambda: False, PROBE_SPACING)
    port.wait_for(lambda: False, timeout)
    found = sorted(set(listener.answered) | set(listener.states))
    states = dict(listener.states)
    return [_read(port, node, states.get(node), node in listener.answered, sdo_timeout)
            for node in found]  # fmt: skip


def scan_bus(config: BusConfig, *, listen: float = 0.3, timeout: float = 0.1) -> list[NodeReport]:
    """:func:`scan` on the bus ``config`` opens (and closes)."""
    with config.open() as bus:
        return scan(FramePort(bus), listen=listen, timeout=timeout)


def _read(
    port: FramePort, node: int, nmt_state: str | None, answers_sdo: bool, timeout: float
) -> NodeReport:
    """One node's objects (none for a node heard but not answering SDO: stopped)."""
    if not answers_sdo:
        return NodeReport(node, None, nmt_state)
    client = SdoClient(port, node, timeout=timeout)
    values: dict[str, Value | None] = {}
    unanswered: list[str] = []
    refused: list[str] = []
    objects = {"device_type": (Index.DEVICE_TYPE, 0, DataType.UNSIGNED32), **_OBJECTS}
    for field, (index, sub, data_type) in objects.items():
        values[field] = None
        try:
            values[field] = _upload(client, index, sub, data_type)
        except LinkTimeoutError:
            unanswered.append(f"0x{index:04X}:{sub:02X}")
        except LinkError as err:  # one object's odd answer: said, and the scan goes on
            refused.append(str(err).removeprefix(f"node {node}: "))
    return NodeReport(
        node, _int(values.pop("device_type")), nmt_state, unanswered=tuple(unanswered),
        refused=tuple(refused), name=str(values["name"]) if values["name"] is not None else None,
        **{k: _int(v) for k, v in values.items() if k != "name"},
    )  # fmt: skip


def _int(value: Value | None) -> int | None:
    return value if isinstance(value, int) else None


def _upload(client: SdoClient, index: int, sub: int, data_type: DataType) -> Value | None:
    """An object decoded as the standard types it; None if the node has no such object."""
    try:
        raw = client.upload(index, sub)
    except SdoAbortError as err:
        if err.code in _ABSENT:
            return None
        raise LinkError(f"node {client.node_id}: 0x{index:04X}:{sub:02X}: {err}") from err
    try:
        return codec.decode_value(data_type, raw)
    except DecodeError as err:
        raise LinkError(f"node {client.node_id}: 0x{index:04X}:{sub:02X}: {err}") from err


def _modes(bits: int) -> str:
    names = [m.name for m in SupportedDriveModes if bits & m]
    return ", ".join(n for n in names if n) or "none"


def describe(report: NodeReport) -> list[str]:
    """The lines ``hil scan`` prints for one node."""

    def hexa(value: int | None) -> str:
        return "absent" if value is None else f"0x{value:08X}"

    r = report
    heard = r.nmt_state or (
        "not heard" if r.heartbeat_ms in (None, 0) else f"not heard (heartbeat {r.heartbeat_ms} ms)"
    )
    if r.device_type is None:
        why = "; ".join([*r.refused, *(f"no answer for {u}" for u in r.unanswered)])
        answer = f"no device type 0x1000 ({why})" if why else "no SDO answer"
        return [f"node {r.node_id}: {answer}; NMT {heard}"]
    kind = "CiA 402 drive" if r.is_drive else f"profile {r.device_type & 0xFFFF}"
    lines = [f"node {r.node_id}: {r.name or '(no device name 0x1008)'}"]
    lines.append(f"  device type   0x{r.device_type:08X} ({kind})")
    lines.append(
        f"  identity      vendor {hexa(r.vendor_id)}, product {hexa(r.product_code)}, "
        f"revision {hexa(r.revision)}, serial {hexa(r.serial)}"
    )
    if r.supported_modes is not None:
        lines.append(f"  modes         0x{r.supported_modes:08X} ({_modes(r.supported_modes)})")
    if r.rated_torque_mnm is not None:
        lines.append(f"  rated torque  {r.rated_torque_mnm} mN m (0x6076)")
    if r.encoder_increments is not None:
        revs = r.encoder_revolutions if r.encoder_revolutions is not None else 1
        lines.append(f"  encoder       {r.encoder_increments} counts / {revs} rev (0x608F)")
    if r.feed_um is not None:
        revs = r.feed_revolutions if r.feed_revolutions is not None else 1
        lines.append(f"  feed          {r.feed_um} um / {revs} rev (0x6092)")
    elif r.is_drive:
        lines.append("  feed          no feed constant 0x6092 (give the lead)")
    if r.position_counts is not None:
        lines.append(f"  position      {r.position_counts} counts (0x6064)")
    state = r.power_state or "no statusword"
    lines.append(f"  state         NMT {heard}; {state}")
    if r.unanswered:
        lines.append(f"  no answer for {', '.join(r.unanswered)}")
    for refusal in r.refused:
        lines.append(f"  refused       {refusal}")
    return lines
