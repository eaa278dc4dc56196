"""Supervision of the drive's connection to its master: heartbeat consumer and RPDO deadlines.

Pure logic over the object store and times handed in [s, the node's clock]; the node feeds it
the frames' arrival times and asks, at every SYNC and tick, what was lost. What the drive then
does (EMCY, the abort connection option 0x6007) is the node's job.

* Heartbeat consumer 0x1016 (CiA 301): each sub-entry names a producer (bits 16-23, node id) and
  its heartbeat time (bits 0-15, [ms]; 0 or node id 0 = not monitored). Monitoring starts with
  the first heartbeat received from that producer; a heartbeat time without one is a loss,
  reported once, until the producer is heard again.
* RPDO deadline monitoring (CiA 301, event timer 0x1400+n-1:5 of an RPDO [ms], 0 = off): starts
  with the first reception of that RPDO; an event-timer period without one is a loss, reported
  once, until the RPDO is received again. An emulated drive may be late to answer a SYNC
  (descheduled, :meth:`ConnectionMonitor.sync_answered`), which delays a lockstep master's
  next RPDO: an RPDO last received before that SYNC has its deadline moved by the delay.
"""

from __future__ import annotations

from dataclasses import dataclass

from drive_emulator.od_node import ObjectStore
from drive_emulator.pdo_node import PdoConfig
from protocols import units
from protocols.codec import Function, cob_id
from protocols.od import Index


@dataclass(frozen=True)
class Loss:
    """One lost connection: a heartbeat producer (``node_id``) or an RPDO (``rpdo``), and the
    time [ms] it was allowed."""

    time_ms: int
    node_id: int = 0
    rpdo: int = 0


@dataclass(frozen=True)
class SyncAnswer:
    """A SYNC's arrival and the node's answer to it (its TPDOs sent) [s, the node's clock]."""

    arrived: float
    sent: float

    @property
    def delay(self) -> float:
        """How long the answer took [s]."""
        return self.sent - self.arrived


class ConnectionMonitor:
    """The heartbeat consumer and the RPDO deadlines of the drive whose objects are ``store``."""

    def __init__(self, store: ObjectStore) -> None:
        self._store = store
        self._producers: dict[int, tuple[int, float]] = {}  # COB-ID -> (node id, time [s])
        self._heard: dict[int, float] = {}  # COB-ID -> last arrival [s], armed producers
        self._rpdo_times: dict[int, float] = {}  # RPDO number -> event timer [s]
        self._rpdo_seen: dict[int, float] = {}  # RPDO number -> last arrival [s], armed
        self._answer: SyncAnswer | None = None  # to the last SYNC
        self._answered: set[int] = set()  # RPDOs not received since that SYNC
        self.reload_heartbeat()

    # -- heartbeat consumer ---------------------------------------------------------------
    def reload_heartbeat(self) -> None:
        """Re-read 0x1016 (after a write or a reset); monitoring starts anew."""
        self._producers = {}
        for sub in self._store.od.subindices(Index.CONSUMER_HEARTBEAT_TIME):
            if sub == 0:
                continue
            value = self._store.get_int(Index.CONSUMER_HEARTBEAT_TIME, sub)
            node_id, time_ms = (value >> 16) & 0xFF, value & 0xFFFF
            if 1 <= node_id <= 127 and time_ms > 0:
                key = cob_id(Function.HEARTBEAT, node_id)
                self._producers[key] = (node_id, units.milliseconds_to_seconds(time_ms))
        self._heard = {}

    def watches(self, can_id: int) -> bool:
        """True if ``can_id`` is the heartbeat of a monitored producer."""
        return can_id in self._producers

    def heartbeat(self, can_id: int, received: float) -> None:
        """A heartbeat (or boot-up) of a monitored producer arrived at ``received``."""
        if can_id in self._producers:
            self._heard[can_id] = received

    # -- RPDO deadlines -------------------------------------------------------------------
    def reload_rpdos(self, rpdos: tuple[PdoConfig, ...]) -> None:
        """The RPDOs as configured now; monitoring starts anew."""
        self._rpdo_times = {
            c.number: units.milliseconds_to_seconds(c.event_timer)
            for c in rpdos
            if c.valid and c.event_timer > 0
        }
        self._rpdo_seen = {}
        self._answered = set()

    def restart_rpdos(self) -> None:
        """Forget the RPDOs' arrivals (NMT state change): their deadlines start with the next
        reception in OPERATIONAL. Heartbeat monitoring goes on (CiA 301: it starts with the
        first heartbeat and only a reset, or a write of 0x1016, starts it anew), so a master
        that dies after its NMT start is still found out."""
        self._rpdo_seen = {}
        self._answered = set()

    def rpdo(self, number: int, received: float) -> None:
        """RPDO ``number`` (of the right length) arrived at ``received``."""
        if number in self._rpdo_times:
            self._rpdo_seen[number] = received
            self._answered.discard(number)

    def sync_answered(self, arrived: float, sent: float) -> None:
        """The SYNC that arrived at ``arrived`` was answered (its TPDOs sent) at ``sent`` [s].

        A master in lockstep sends its next RPDO once it has the drive's TPDOs, so a drive late
        to answer (an emulator descheduled between a SYNC's arrival and its answer; a real
        drive answers at once) delays it: an RPDO last received before this SYNC (in the order
        frames are handled, which arrival stamps need not keep) has its deadline moved by the
        answer's delay, once the answer is sent (a SYNC queued behind it is judged by arrivals
        alone)."""
        self._answer = SyncAnswer(arrived, sent)
        self._answered = set(self._rpdo_seen)

    def answer_sent(self, sent: float) -> None:
        """The answer to the last SYNC is known to be out only at ``sent`` [s] (with the other
        answers a master in lockstep waits for as well: the nodes sharing a host)."""
        if self._answer is not None and sent > self._answer.sent:
            self._answer = SyncAnswer(self._answer.arrived, sent)

    # -- supervision ----------------------------------------------------------------------
    def lost(self, now: float) -> list[Loss]:
        """The connections lost by ``now``, each reported once (disarmed until heard again);
        the RPDOs allowing for the delay of the answer to the last SYNC (:meth:`sync_answered`)."""
        answer = self._answer
        losses: list[Loss] = []
        for key, last in list(self._heard.items()):
            node_id, allowed = self._producers[key]
            if now - last > allowed:
                del self._heard[key]
                losses.append(Loss(round(allowed * 1000), node_id=node_id))
        for number, last in list(self._rpdo_seen.items()):
            allowed = self._rpdo_times[number]
            if answer is not None and answer.sent <= now and number in self._answered:
                last += answer.delay
            if now - last > allowed:
                del self._rpdo_seen[number]
                losses.append(Loss(round(allowed * 1000), rpdo=number))
        return losses
