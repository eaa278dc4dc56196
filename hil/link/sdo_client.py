"""An SDO client (CiA 301): expedited and segmented upload and download, with explicit timeouts.

It uses the same codec as the drive's SDO server (:mod:`protocols.codec`) and takes every data
type from the object dictionary it is given (default: the shipped EDS for the node id, the one
the emulated drive serves), so that a call names the object only: ``read(Index.DEVICE_TYPE)``,
``write(Index.MODES_OF_OPERATION, 0, OperationMode.CYCLIC_SYNCHRONOUS_TORQUE)``. An object the
dictionary lacks raises :class:`~kernel.errors.LinkError` before anything is sent.

Every request waits for its answer at most ``timeout`` seconds; on silence it sends the abort
0x05040000 (SDO protocol timed out) and raises :class:`~kernel.errors.LinkTimeoutError`; an
abort from the server raises :class:`~protocols.errors.SdoAbortError` with the server's code.
"""

from __future__ import annotations

from collections import deque

import can

from hil.link.port import FramePort
from kernel.errors import LinkError, LinkTimeoutError
from protocols import codec
from protocols.abort_codes import AbortCode
from protocols.datatypes import Value
from protocols.errors import DecodeError, SdoAbortError
from protocols.od import ObjectDictionary, ObjectEntry, load


class SdoClient:
    """SDO client of the drive ``node_id``, talking through ``port``.

    dictionary: the drive's object dictionary (the data type of every object read or written),
    default the shipped EDS for ``node_id``; timeout [s]: the wait for each answer.
    """

    def __init__(
        self,
        port: FramePort,
        node_id: int,
        *,
        dictionary: ObjectDictionary | None = None,
        timeout: float = 0.5,
    ) -> None:
        self.port = port
        self.node_id = codec.check_node_id(node_id)
        self.dictionary = load(self.node_id) if dictionary is None else dictionary
        self.timeout = timeout
        self._rx = codec.cob_id(codec.Function.SDO_RX, node_id)
        self._responses: deque[bytes] = deque()
        port.subscribe(codec.cob_id(codec.Function.SDO_TX, node_id), self._on_response)

    def _on_response(self, msg: can.Message) -> None:
        self._responses.append(bytes(msg.data))

    def _exchange(self, request: codec.SdoRequest, index: int, subindex: int) -> codec.SdoResponse:
        self._responses.clear()
        self.port.send(self._rx, codec.encode_sdo_request(request))
        if not self.port.wait_for(lambda: bool(self._responses), self.timeout):
            abort = codec.AbortTransfer(index, subindex, AbortCode.SDO_PROTOCOL_TIMED_OUT)
            self.port.send(self._rx, codec.encode_sdo_request(abort))
            raise LinkTimeoutError(
                f"node {self.node_id}: no SDO answer for 0x{index:04X}:{subindex:02X} "
                f"within {self.timeout:g} s"
            )
        try:
            response = codec.decode_sdo_response(self._responses.popleft())
        except DecodeError as err:
            raise LinkError(f"node {self.node_id}: malformed SDO answer: {err}") from err
        if isinstance(response, codec.AbortTransfer):
            raise SdoAbortError(response.code, response.index, response.subindex)
        initiate = (codec.InitiateUploadResponse, codec.InitiateDownloadResponse)
        if isinstance(response, initiate) and (response.index, response.subindex) != (
            index,
            subindex,
        ):
            raise LinkError(
                f"node {self.node_id}: SDO answer for 0x{response.index:04X}:"
                f"{response.subindex:02X}, asked for 0x{index:04X}:{subindex:02X}"
            )
        return response

    def upload(self, index: int, subindex: int = 0) -> bytes:
        """Read an object's raw bytes (expedited or segmented, as the server chooses)."""
        first = self._exchange(codec.InitiateUploadRequest(index, subindex), index, subindex)
        if not isinstance(first, codec.InitiateUploadResponse):
            raise LinkError(f"node {self.node_id}: unexpected SDO answer {first!r}")
        if first.expedited:
            return first.data
        data = bytearray()
        toggle = False
        while True:
            segment = self._exchange(codec.UploadSegmentRequest(toggle), index, subindex)
            if not isinstance(segment, codec.UploadSegmentResponse) or segment.toggle != toggle:
                self._abort(index, subindex, AbortCode.TOGGLE_BIT_NOT_ALTERNATED)
            assert isinstance(segment, codec.UploadSegmentResponse)
            data += segment.data
            if segment.last:
                break
            toggle = not toggle
        if first.size is not None and first.size != len(data):
            raise LinkError(
                f"node {self.node_id}: 0x{index:04X}:{subindex:02X} announced {first.size} "
                f"bytes, sent {len(data)}"
            )
        return bytes(data)

    def download(self, index: int, subindex: int, data: bytes) -> None:
        """Write an object's raw bytes: expedited up to 4 bytes, segmented beyond."""
        if 1 <= len(data) <= 4:
            request = codec.InitiateDownloadRequest(index, subindex, True, len(data), data)
            answer = self._exchange(request, index, subindex)
            if not isinstance(answer, codec.InitiateDownloadResponse):
                raise LinkError(f"node {self.node_id}: unexpected SDO answer {answer!r}")
            return
        request = codec.InitiateDownloadRequest(index, subindex, False, len(data))
        answer = self._exchange(request, index, subindex)
        if not isinstance(answer, codec.InitiateDownloadResponse):
            raise LinkError(f"node {self.node_id}: unexpected SDO answer {answer!r}")
        toggle = False
        for start in range(0, max(len(data), 1), 7):
            chunk = data[start : start + 7]
            last = start + 7 >= len(data)
            segment = codec.DownloadSegmentRequest(toggle, chunk, last)
            reply = self._exchange(segment, index, subindex)
            if not isinstance(reply, codec.DownloadSegmentResponse) or reply.toggle != toggle:
                self._abort(index, subindex, AbortCode.TOGGLE_BIT_NOT_ALTERNATED)
            toggle = not toggle

    def entry(self, index: int, subindex: int = 0) -> ObjectEntry:
        """The dictionary's entry for ``index:subindex``; LinkError if it has none."""
        try:
            return self.dictionary.entry(index, subindex)
        except KeyError:
            raise LinkError(
                f"node {self.node_id}: 0x{index:04X}:{subindex:02X} is not in the object dictionary"
            ) from None

    def read(self, index: int, subindex: int = 0) -> Value:
        """Upload an object and decode it as the dictionary types it."""
        data_type = self.entry(index, subindex).data_type
        raw = self.upload(index, subindex)
        try:
            return codec.decode_value(data_type, raw)
        except DecodeError as err:
            raise LinkError(f"node {self.node_id}: 0x{index:04X}:{subindex:02X}: {err}") from err

    def read_int(self, index: int, subindex: int = 0) -> int:
        """:meth:`read` for an object of an integer type."""
        value = self.read(index, subindex)
        if not isinstance(value, int):
            raise LinkError(f"node {self.node_id}: 0x{index:04X}:{subindex:02X} is not a number")
        return value

    def write(self, index: int, subindex: int, value: Value) -> None:
        """Encode ``value`` (strictly) as the dictionary types the object, and download it."""
        data_type = self.entry(index, subindex).data_type
        self.download(index, subindex, codec.encode_value(data_type, value))

    def _abort(self, index: int, subindex: int, code: int) -> None:
        self.port.send(
            self._rx, codec.encode_sdo_request(codec.AbortTransfer(index, subindex, code))
        )
        raise SdoAbortError(code, index, subindex, "client aborted the transfer")
