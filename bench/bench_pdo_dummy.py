"""What dummy entries in a PDO mapping cost per cycle, on both ends of the link.

For the second emulated drive's fixed mapping (``protocols/drives/fixed-map-drive.eds``) and the
same mapping padded with CiA 301 dummies (``tests/data/dummy-map-drive.eds``: RPDO1 with a
16-bit, TPDO1 with an 8-bit dummy), prints the median time per call, in one run, of what every
cycle does with RPDO1 and TPDO1: the link's struct pack and unpack (``pdo_struct``, as
:class:`hil.link.cia402.CiA402Link` packs the command and decodes the feedback) and the
emulated drive's RPDO decode and TPDO sample (:class:`drive_emulator.pdo_node.PdoEngine`), and
the ratio padded / plain.

    python bench/bench_pdo_dummy.py [--calls N] [--repeats R]
"""

from __future__ import annotations

import argparse
import statistics
import sys
import timeit
from collections.abc import Callable
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from drive_emulator.od_node import ObjectStore
from drive_emulator.pdo_node import PdoEngine
from hil.link.fixed_pdo import fixed_plan
from protocols import codec, od

ROOT = Path(__file__).resolve().parents[1]
DRIVES = {
    "plain": ROOT / "protocols" / "drives" / "fixed-map-drive.eds",
    "padded": ROOT / "tests" / "data" / "dummy-map-drive.eds",
}


def _cases(eds: Path) -> dict[str, Callable[[], object]]:
    """The per-cycle operations on RPDO1 and TPDO1 of the drive ``eds`` describes."""
    dictionary = od.load(1, eds)
    mappings = fixed_plan(dictionary, eds.name).mappings(1, dictionary)
    rpdo, tpdo = mappings[0x201], mappings[0x181]
    rpdo_struct, tpdo_struct = codec.pdo_struct(rpdo), codec.pdo_struct(tpdo)
    # controlword, target torque (and, plain, the mode); statusword, position, mode display
    command = [0x000F, -123, 10][: len(codec.carried(rpdo))]
    frame = rpdo_struct.pack(*command)
    feedback = tpdo_struct.pack(*[0x1237, 4096, 10][: len(codec.carried(tpdo))])
    engine = PdoEngine(ObjectStore(dictionary))
    rpdo1, tpdo1 = engine.rpdos[0], engine.tpdos[0]
    return {
        "link: pack RPDO1": lambda: rpdo_struct.pack(*command),
        "link: unpack TPDO1": lambda: tpdo_struct.unpack(feedback),
        "drive: decode RPDO1": lambda: engine.decode(rpdo1, frame),
        "drive: sample TPDO1": lambda: engine.sample(tpdo1),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--calls", type=int, default=20_000)
    parser.add_argument("--repeats", type=int, default=7)
    args = parser.parse_args()
    cases = {name: _cases(path) for name, path in DRIVES.items()}
    print(f"median of {args.repeats} x {args.calls} calls [ns/call]")
    print(f"{'operation':<22} {'plain':>8} {'padded':>8} {'ratio':>6}")
    for operation in cases["plain"]:
        medians = {
            name: statistics.median(
                timeit.repeat(ops[operation], number=args.calls, repeat=args.repeats)
            )
            / args.calls
            * 1e9
            for name, ops in cases.items()
        }
        ratio = medians["padded"] / medians["plain"]
        print(f"{operation:<22} {medians['plain']:8.0f} {medians['padded']:8.0f} {ratio:6.2f}")


if __name__ == "__main__":
    main()
