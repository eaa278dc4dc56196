"""The controller's CiA 402 link against the emulated drive: in one process over a virtual bus
and across two processes over udp_loopback, in lockstep."""

from __future__ import annotations

import itertools
import math

import can
import pytest

from hil.bus import BusConfig
from tests.bench_support import drive_process, drive_thread, pd_trial

CYCLES = 1500


def test_link_connects_reads_scaling_and_tracks_a_sine_in_process() -> None:
    with (
        drive_thread("hapticmaster-z") as (channel, nodes),
        can.Bus(interface="virtual", channel=channel, receive_own_messages=False) as bus,
    ):
        samples, stats, link = pd_trial(bus, CYCLES)
    assert link.info is not None
    assert link.info.counts_per_rev == 2000
    assert link.info.rated_torque == pytest.approx(0.136)
    assert link.info.max_torque == pytest.approx(0.068 * 20)
    assert link.info.lead == pytest.approx(0.0102)
    # the largest command: the drive's max torque 0x6072 (20 A x 0.068 N m/A) at the nut
    assert link.force_limit == pytest.approx(0.068 * 20 * 2 * math.pi / 0.0102, rel=1e-3)
    assert stats.cycles == CYCLES and stats.lost_feedback == 0
    # the emulated axis moved as commanded: the PD loop follows the 5 mm sine
    late = samples[CYCLES // 2 :]
    peak = max(abs(s.position) for s in late)
    assert 0.003 < peak < 0.007
    # feedback is the encoder: multiples of one count (5.1 um)
    count = 0.0102 / 2000
    for s in samples[::50]:
        assert s.position / count == pytest.approx(round(s.position / count), abs=1e-6)
    # what the drive applied is what the link sent the cycle before, to the per-mille of the
    # rated torque that the RPDO carries (torque actual 0x6077 comes back in TPDO2), both as
    # forces at the nut: torque 2 pi / lead
    step = 0.136 / 1000 * 2 * math.pi / 0.0102
    for before, after in itertools.pairwise(samples):
        assert after.applied == pytest.approx(
            round(before.force / step) * step, abs=1e-12 * 2 * math.pi / 0.0102
        )
    node = nodes[0]
    assert node.power_state.name == "READY_TO_SWITCH_ON"  # disabled at the end
    assert max(abs(s.force) for s in samples) > 0.01 * 2 * math.pi / 0.0102


def test_same_lockstep_trial_in_one_process_and_across_two_gives_identical_samples() -> None:
    with (
        drive_thread("hapticmaster-z", seed=3) as (channel, _),
        can.Bus(interface="virtual", channel=channel, receive_own_messages=False) as bus,
    ):
        local, local_stats, _ = pd_trial(bus, CYCLES)
    config = BusConfig.for_trial()
    with drive_process(config, "hapticmaster-z", seed=3), config.open() as bus:
        remote, remote_stats, _ = pd_trial(bus, CYCLES)
    assert local_stats.lost_feedback == 0
    assert remote_stats.lost_feedback == 0, "a frame was lost on loopback: rerun"
    assert len(local) == len(remote) == CYCLES
    assert remote == local
    assert remote_stats.real_time_factor > 0
    assert not math.isnan(remote_stats.cycles_per_second)
