"""BusConfig: python-can configuration sources, opening buses, the click options."""

from __future__ import annotations

import os
import pickle
import socket
import threading
import time
import uuid
from collections.abc import Iterator
from pathlib import Path

import can
import can.interfaces.virtual
import can.util
import click
import pytest
from click.testing import CliRunner

from hil.bus import (
    DEFAULT_UDP_GROUP,
    DEFAULT_UDP_PORT,
    BusConfig,
    free_udp_port,
    socketcan_available,
)
from hil.bus.loopback import LoopbackUdpBus
from hil.bus.wrappers import ForwardingBus, NoEchoBus
from hil.cli.bus_options import BusOptions, bus_options
from kernel.errors import ConfigError

CAN_ENV = ("CAN_INTERFACE", "CAN_CHANNEL", "CAN_BITRATE", "CAN_CONFIG")
RECV_TIMEOUT = 1.0  # s; recv returns as soon as a frame is there
NOTHING_TIMEOUT = 0.05  # s; how long to listen for a frame that must not come


def _open_fds() -> set[str]:
    try:
        return set(os.listdir("/proc/self/fd"))
    except OSError:
        return set()


@pytest.fixture(autouse=True)
def isolated_can_config(monkeypatch: pytest.MonkeyPatch) -> None:
    """Hide the machine's python-can configuration (env, can.rc, ~/.canrc) from every test."""
    for name in list(os.environ):
        if name.startswith(CAN_ENV):
            monkeypatch.delenv(name)
    monkeypatch.setattr(can, "rc", {})
    monkeypatch.setattr(can.util, "CONFIG_FILES", [])


@pytest.fixture(autouse=True)
def no_leaks() -> Iterator[None]:
    """Fail a test that leaves a thread, a virtual channel or a socket open."""
    threads, fds = set(threading.enumerate()), _open_fds()
    yield
    deadline = time.monotonic() + 1.0
    while (extra := set(threading.enumerate()) - threads) and time.monotonic() < deadline:
        time.sleep(0.01)
    assert not extra, f"threads left running: {extra}"
    assert not can.interfaces.virtual.channels, "virtual channels left open"
    assert not _open_fds() - fds, "file descriptors (sockets) left open"


def _frame(can_id: int = 0x181, data: bytes = b"\x01\x02\x03\x04") -> can.Message:
    return can.Message(arbitration_id=can_id, data=data, is_extended_id=False)


# -- resolve ---------------------------------------------------------------------------------


def test_defaults_are_udp_loopback_on_python_cans_group() -> None:
    config = BusConfig.resolve()
    assert config.interface == "udp_loopback"
    assert config.channel == DEFAULT_UDP_GROUP == "239.74.163.2"
    assert config.port == DEFAULT_UDP_PORT == 43113
    assert config.bitrate == 1_000_000
    assert dict(config.extra) == {}


def test_explicit_arguments_win(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("CAN_INTERFACE", "socketcan")
    monkeypatch.setenv("CAN_CHANNEL", "can0")
    config = BusConfig.resolve("virtual", "bench-a", 500_000)
    assert config == BusConfig("virtual", "bench-a", 500_000)
    udp = BusConfig.resolve("udp_multicast", "239.74.163.2", port=24001)
    assert (udp.channel, udp.port) == ("239.74.163.2", 24001)


def test_environment_variables(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("CAN_INTERFACE", "virtual")
    monkeypatch.setenv("CAN_CHANNEL", "from-env")
    monkeypatch.setenv("CAN_BITRATE", "250000")
    assert BusConfig.resolve() == BusConfig("virtual", "from-env", 250_000)
    assert BusConfig.resolve(channel="mine").channel == "mine"


def test_can_config_json_carries_port_and_extra(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("CAN_CHANNEL", "239.74.163.2")
    monkeypatch.setenv("CAN_CONFIG", '{"port": 24002, "hop_limit": 2}')
    config = BusConfig.resolve()  # no interface anywhere: the bench default
    assert config.interface == "udp_loopback"
    assert (config.channel, config.port) == ("239.74.163.2", 24002)
    assert dict(config.extra) == {"hop_limit": 2}
    assert config.bus_kwargs() == {
        "interface": "udp_loopback",
        "channel": "239.74.163.2",
        "ignore_config": True,
        "port": 24002,
        "hop_limit": 2,
    }


def test_context_selects_suffixed_variables(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("CAN_INTERFACE_RIG", "virtual")
    monkeypatch.setenv("CAN_CHANNEL_RIG", "rig")
    assert BusConfig.resolve(context="RIG") == BusConfig("virtual", "rig")
    assert BusConfig.resolve().interface == "udp_loopback"


def test_config_file(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    path = tmp_path / "can.conf"
    path.write_text(
        "[default]\ninterface = virtual\nchannel = file-chan\nbitrate = 125000\n"
        "[rig]\ninterface = udp_multicast\nchannel = 239.74.163.2\nport = 24003\n",
        encoding="utf-8",
    )
    assert BusConfig.resolve(config_file=path) == BusConfig("virtual", "file-chan", 125_000)
    rig = BusConfig.resolve(config_file=path, context="rig")
    assert rig == BusConfig("udp_multicast", "239.74.163.2", 125_000, port=24003)
    monkeypatch.setenv("CAN_CHANNEL", "env-chan")  # python-can: environment before file
    assert BusConfig.resolve(config_file=path).channel == "env-chan"


def test_unknown_interface_is_a_one_line_config_error(monkeypatch: pytest.MonkeyPatch) -> None:
    with pytest.raises(ConfigError) as info:
        BusConfig.resolve(interface="nope")
    assert "\n" not in str(info.value)
    assert "'interface'" in str(info.value) and "nope" in str(info.value)
    assert isinstance(info.value.__cause__, can.CanInterfaceNotImplementedError)
    monkeypatch.setenv("CAN_INTERFACE", "also-nope")
    with pytest.raises(ConfigError, match="also-nope"):
        BusConfig.resolve()
    with pytest.raises(ConfigError, match="'interface'"):
        BusConfig("nope", "x")


@pytest.mark.parametrize("channel", ["10.1.2.3", "not-an-address", "fe80::1"])
def test_udp_multicast_needs_a_multicast_group(channel: str) -> None:
    with pytest.raises(ConfigError, match="'channel': an IP multicast group"):
        BusConfig("udp_multicast", channel)


def test_bad_values_are_config_errors(monkeypatch: pytest.MonkeyPatch) -> None:
    with pytest.raises(ConfigError, match="'bitrate'"):
        BusConfig("virtual", "x", 0)
    with pytest.raises(ConfigError, match="'port'"):
        BusConfig("udp_multicast", "239.74.163.2", port=70_000)
    with pytest.raises(ConfigError, match="'channel'"):
        BusConfig.resolve("pcan")  # no channel anywhere, and no default for hardware
    monkeypatch.setenv("CAN_CONFIG", "{not json")
    with pytest.raises(ConfigError, match="'config'"):
        BusConfig.resolve()


def test_config_is_frozen_and_hashable() -> None:
    config = BusConfig("virtual", "x", extra={"receive_own_messages": True})
    with pytest.raises(AttributeError):
        config.channel = "y"  # type: ignore[misc]
    with pytest.raises(TypeError):
        config.extra["rx_queue_size"] = 1  # type: ignore[index]
    assert hash(config) == hash(BusConfig("virtual", "x"))


def test_config_pickles_with_its_extra_keywords() -> None:
    config = BusConfig("udp_multicast", "239.74.163.2", port=24005, extra={"hop_limit": 2})
    copy = pickle.loads(pickle.dumps(config))
    assert copy == config and copy.extra["hop_limit"] == 2


# -- free ports ------------------------------------------------------------------------------


def test_free_udp_port_and_for_trial() -> None:
    ports = {free_udp_port() for _ in range(20)}
    assert len(ports) == 20
    assert all(20_000 <= port < 32_768 for port in ports)
    first, second = BusConfig.for_trial(), BusConfig.for_trial(bitrate=500_000)
    assert first.interface == second.interface == "udp_loopback"
    assert first.port != second.port
    assert second.bitrate == 500_000


# -- opening buses ---------------------------------------------------------------------------


def test_virtual_bus_exchange() -> None:
    config = BusConfig("virtual", f"test-{uuid.uuid4().hex[:8]}")
    with config.open() as a, config.open() as b:
        a.send(_frame())
        received = b.recv(RECV_TIMEOUT)
        assert received is not None and received.data == b"\x01\x02\x03\x04"
        assert a.recv(0) is None  # python-can's virtual bus: no own messages by default


def test_udp_loopback_exchange_without_own_echo() -> None:
    config = BusConfig.for_trial()
    with config.open() as a, config.open() as b:
        assert isinstance(a, LoopbackUdpBus)
        a.send(_frame(0x080, b""))
        sync = b.recv(RECV_TIMEOUT)
        assert sync is not None and sync.arbitration_id == 0x080 and sync.dlc == 0
        b.send(_frame(0x181, bytes(range(8))))
        tpdo = a.recv(RECV_TIMEOUT)
        assert tpdo is not None and tpdo.data == bytes(range(8))
        assert a.recv(NOTHING_TIMEOUT) is None  # a's own SYNC came back and was dropped
        assert b.recv(NOTHING_TIMEOUT) is None


def test_udp_loopback_with_a_notifier() -> None:
    config = BusConfig.for_trial()
    with config.open() as a, config.open() as b:
        reader = can.BufferedReader()
        notifier = can.Notifier(b, [reader], timeout=0.01)
        try:
            a.send(_frame(0x201, b"\x10\x00"))
            heard = reader.get_message(RECV_TIMEOUT)
        finally:
            notifier.stop()
        assert heard is not None and heard.arbitration_id == 0x201


def test_udp_loopback_trials_on_separate_ports_do_not_mix() -> None:
    first, second = BusConfig.for_trial(), BusConfig.for_trial()
    with first.open() as a, first.open() as a2, second.open() as b:
        a.send(_frame())
        assert a2.recv(RECV_TIMEOUT) is not None
        assert b.recv(NOTHING_TIMEOUT) is None


def test_udp_loopback_stays_on_this_host() -> None:
    """The bench's bus sends from 127.0.0.1 with TTL 0 and listens on loopback only."""
    config = BusConfig.for_trial()
    with config.open() as bus:
        assert isinstance(bus, LoopbackUdpBus)
        tx = bus._tx
        assert tx.getsockname()[0] == "127.0.0.1"
        assert tx.getsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_TTL) == 0
        interface = tx.getsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_IF, 4)
        assert socket.inet_ntoa(interface) == "127.0.0.1"


def test_plain_python_can_udp_multicast_is_still_available() -> None:
    config = BusConfig("udp_multicast", DEFAULT_UDP_GROUP, port=free_udp_port())
    assert config.bus_kwargs()["interface"] == "udp_multicast"  # python-can's own bus
    try:
        bus = config.open()
    except ConfigError as err:  # joining on the default interface needs a multicast route
        pytest.skip(f"python-can's udp_multicast cannot open here: {err}")
    with bus:
        assert isinstance(bus, NoEchoBus)  # a multicast socket hears itself; a CAN node not


def test_forwarding_bus_passes_filters_down() -> None:
    channel = f"test-{uuid.uuid4().hex[:8]}"
    with (
        ForwardingBus(can.Bus(interface="virtual", channel=channel, ignore_config=True)) as rx,
        can.Bus(interface="virtual", channel=channel, ignore_config=True) as tx,
    ):
        rx.set_filters([{"can_id": 0x180, "can_mask": 0x780, "extended": False}])
        assert rx.inner.filters == rx.filters
        tx.send(_frame(0x701))
        tx.send(_frame(0x181))
        received = rx.recv(RECV_TIMEOUT)
        assert received is not None and received.arbitration_id == 0x181


def test_socketcan_unusable_here_is_a_config_error() -> None:
    usable, _ = socketcan_available("vcan0")
    if usable:
        pytest.skip("socketcan vcan0 is usable here")
    with pytest.raises(ConfigError, match=r"^bus socketcan:vcan0 .*'channel'") as info:
        BusConfig("socketcan", "vcan0").open()
    assert "\n" not in str(info.value)
    assert info.value.__cause__ is not None


def test_socketcan_exchange() -> None:
    usable, reason = socketcan_available("vcan0")
    if not usable:
        pytest.skip(reason)
    config = BusConfig("socketcan", "vcan0")
    with config.open() as a, config.open() as b:
        a.send(_frame())
        received = b.recv(RECV_TIMEOUT)
        assert received is not None and received.data == b"\x01\x02\x03\x04"


def test_socketcan_available_reports_a_reason() -> None:
    usable, reason = socketcan_available("no-such-can-if")
    assert not usable
    assert reason and "\n" not in reason


# -- click -----------------------------------------------------------------------------------


@click.command()
@click.option("--cycles", type=int, default=1)
@bus_options
def show(bus: BusOptions, cycles: int) -> None:
    click.echo(f"{bus.resolve().describe()} cycles={cycles}{' explicit' if bus.explicit else ''}")


def test_bus_options_defaults() -> None:
    result = CliRunner().invoke(show, [])
    assert result.exit_code == 0, result.output
    assert result.output.startswith("udp_loopback:")
    assert ":43113 @ 1000000 bit/s cycles=1" in result.output


def test_bus_options_explicit() -> None:
    result = CliRunner().invoke(show, ["-i", "virtual", "-c", "x", "-b", "500000", "--cycles", "3"])
    assert result.exit_code == 0, result.output
    assert result.output == "virtual:x @ 500000 bit/s cycles=3 explicit\n"
    result = CliRunner().invoke(
        show, ["--interface", "udp_multicast", "--channel", "239.74.163.2", "--port", "24004"]
    )
    assert result.output == "udp_multicast:239.74.163.2:24004 @ 1000000 bit/s cycles=1 explicit\n"


def test_bus_options_config_file_and_environment(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    path = tmp_path / "can.ini"
    path.write_text("[default]\ninterface = virtual\nchannel = from-file\n", encoding="utf-8")
    result = CliRunner().invoke(show, ["--can-config", str(path), "-b", "250000"])
    assert result.output == "virtual:from-file @ 250000 bit/s cycles=1\n"
    monkeypatch.setenv("CAN_INTERFACE", "virtual")
    monkeypatch.setenv("CAN_CHANNEL", "from-env")
    result = CliRunner().invoke(show, [])
    assert result.output == "virtual:from-env @ 1000000 bit/s cycles=1\n"


def test_bus_options_bad_interface_is_a_usage_error() -> None:
    result = CliRunner().invoke(show, ["-i", "nope"])
    assert result.exit_code == 2
    assert "'interface'" in result.output and "nope" in result.output
    assert "Traceback" not in result.output


# -- the udp_loopback plugin ------------------------------------------------------------------


def test_python_can_opens_the_loopback_bus_by_its_interface_name() -> None:
    config = BusConfig.for_trial()
    assert "udp_loopback" in can.VALID_INTERFACES  # the can.interface entry point
    with (
        can.Bus(interface="udp_loopback", channel=config.channel, port=str(config.port),
                spin_window="0", ignore_config=True) as plain,
        config.open() as ours,
    ):  # fmt: skip
        assert isinstance(plain, LoopbackUdpBus) and plain.spin_window == 0.0
        ours.send(_frame(0x181, b"\x07"))
        heard = plain.recv(RECV_TIMEOUT)
        assert heard is not None and heard.data == b"\x07" and heard.channel == config.channel
        plain.send(_frame(0x201, b"\x08\x09"))
        answer = ours.recv(RECV_TIMEOUT)
        assert answer is not None and answer.arbitration_id == 0x201


@pytest.mark.parametrize(
    ("kwargs", "words"),
    [
        ({"channel": "10.0.0.1"}, "IPv4 multicast group"),
        ({"channel": "ff15::1"}, "IPv4 multicast group"),
        ({"channel": "239.74.163.2", "port": "eighty"}, "port must be an integer"),
        ({"channel": "239.74.163.2", "port": 0}, "1..65535"),
        ({"channel": "239.74.163.2", "spin_window": "-1"}, "spin_window must be >= 0"),
        ({"channel": "239.74.163.2", "receive_own_messages": True}, "not supported"),
        ({"channel": "239.74.163.2", "fd": "maybe"}, "fd must be true or false"),
    ],
)
def test_loopback_bus_refuses_bad_arguments_in_one_line(
    kwargs: dict[str, object], words: str
) -> None:
    with pytest.raises(can.CanInitializationError, match=words) as info:
        LoopbackUdpBus(**kwargs)  # type: ignore[arg-type]
    assert "\n" not in str(info.value)
    with pytest.raises(ConfigError, match="'channel'"):
        BusConfig("udp_loopback", "10.0.0.1")


def test_datagrams_that_are_not_frames_are_skipped_and_counted() -> None:
    config = BusConfig.for_trial()
    with config.open() as bus, config.open() as sender:
        assert isinstance(bus, LoopbackUdpBus)
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as raw:
            raw.setsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_TTL, 0)
            raw.setsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_IF, socket.inet_aton("127.0.0.1"))
            for junk in (b"\xc1", b"not msgpack", b"\x81\xa3foo\x01"):
                raw.sendto(junk, (config.channel, config.port))
        sender.send(_frame(0x181, b"\x01"))
        heard = bus.recv(RECV_TIMEOUT)
        assert heard is not None and heard.arbitration_id == 0x181
        assert bus.undecodable == 3


def test_can_logger_listens_to_a_trial_bus() -> None:
    """python-can's own logger opens the plugin by name and prints what the bench sends."""
    import subprocess
    import sys

    config = BusConfig.for_trial()
    logger = subprocess.Popen(
        [sys.executable, "-m", "can.logger", "-i", "udp_loopback", "-c", config.channel,
         "--bus-kwargs", f"port={config.port}"],
        stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
        env={**os.environ, "PYTHONUNBUFFERED": "1"},
    )  # fmt: skip
    lines: list[str] = []
    reader = threading.Thread(target=lambda: lines.extend(iter(logger.stdout.readline, "")))  # type: ignore[union-attr]
    reader.start()
    try:
        with config.open() as bus:
            deadline = time.monotonic() + 20.0  # until the logger has started and heard one
            while time.monotonic() < deadline and not any("1a5" in x.lower() for x in lines):
                bus.send(_frame(0x1A5, b"\xca\xfe"))
                time.sleep(0.05)
    finally:
        logger.terminate()
        logger.wait(timeout=10.0)
        reader.join()
    heard = [x for x in lines if "1a5" in x.lower()]
    assert heard, "".join(lines)
    assert "ca fe" in heard[0].lower()


# -- the whole configuration to another process -----------------------------------------------


def test_a_config_goes_to_json_and_back_whole() -> None:
    config = BusConfig(
        "udp_loopback", "239.74.163.2", 500_000, port=24011,
        extra={"spin_window": 0.0, "receive_own_messages": False, "wire_time": True},
    )  # fmt: skip
    text = config.to_json()
    assert "\n" not in text
    copy = BusConfig.from_json(text)
    assert copy == config and dict(copy.extra) == dict(config.extra)
    assert pickle.loads(pickle.dumps(config)).extra["spin_window"] == 0.0
    with pytest.raises(ConfigError, match="a BusConfig in JSON"):
        BusConfig.from_json('{"interface": "virtual"}')
    with pytest.raises(ConfigError, match="'extra'"):
        BusConfig("virtual", "x", extra={"thing": object()}).to_json()


def test_wire_time_from_a_config_file_is_a_flag_and_nonsense_is_refused(tmp_path: Path) -> None:
    from hil.bus.wrappers import WireTimeBus

    path = tmp_path / "can.ini"
    channel = f"test-{uuid.uuid4().hex[:8]}"
    head = f"[default]\ninterface = virtual\nchannel = {channel}\n"
    for text, wired in (("True", True), ("false", False), ("0", False)):
        path.write_text(f"{head}wire_time = {text}\n")
        config = BusConfig.resolve(config_file=path)
        with config.open() as bus:
            assert isinstance(bus, WireTimeBus) is wired, text
    path.write_text(f"{head}wire_time = ture\n")
    with pytest.raises(ConfigError, match="'wire_time': true or false, got 'ture'"):
        BusConfig.resolve(config_file=path).open()
    fd_off = LoopbackUdpBus(port=free_udp_port(), fd="false", spin_window="0")
    with fd_off:
        assert fd_off.protocol is can.CanProtocol.CAN_20


def test_an_unregistered_loopback_plugin_says_how_to_register_it(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    monkeypatch.setattr(can, "VALID_INTERFACES", can.VALID_INTERFACES - {"udp_loopback"})
    with pytest.raises(ConfigError, match=r"not registered: install the bench again"):
        BusConfig("udp_loopback", "239.74.163.2")
