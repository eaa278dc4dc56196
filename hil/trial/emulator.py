"""The emulated drive as a child process (``python -m hil drive``), started and stopped for a
trial. The controller side never imports the emulator: it only starts the command."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
from types import TracebackType

from hil.bus import BusConfig
from kernel.errors import LinkError

READY = "ready"


class EmulatedDriveProcess:
    """``python -m hil drive`` for ``plant`` on ``bus``, as a context manager.

    The drive gets the whole bus configuration (every keyword argument in ``bus.extra``, e.g.
    ``spin_window``), so that it opens the very bus this side opens. On entry it waits (at most
    ``ready_timeout`` s) for the drive to say it is ready and keeps the lines it printed before
    (:attr:`banner`); on exit it sends SIGTERM, waits, and kills it if it does not stop. stderr
    is collected in :attr:`errors`. ``plant_overrides`` is the trial's overrides as JSON text
    (``PlantOverrides.to_json``), for the drive to load its plant with.
    """

    def __init__(
        self,
        bus: BusConfig,
        plant: str,
        *,
        seed: int = 0,
        node_id: int = 1,
        truth_socket: str | None = None,
        plant_overrides: str | None = None,
        ready_timeout: float = 30.0,
    ) -> None:
        self.args = [sys.executable, "-m", "hil", "drive", "--plant", plant, "--seed", str(seed)]
        self.args += ["--node-id", str(node_id), "--resolved-bus", bus.to_json()]
        self.args += ["--parent-pid", str(os.getpid())]  # it stops when this process dies
        if truth_socket is not None:
            self.args += ["--truth-socket", truth_socket]
        if plant_overrides is not None:
            self.args += ["--plant-overrides", plant_overrides]
        self.ready_timeout = ready_timeout
        self.banner: list[str] = []
        self.output: list[str] = []
        self.errors: list[str] = []
        self.proc: subprocess.Popen[str] | None = None
        self._readers: list[threading.Thread] = []

    def __enter__(self) -> EmulatedDriveProcess:
        env = dict(os.environ, PYTHONUNBUFFERED="1")
        proc = subprocess.Popen(
            self.args,
            stdin=subprocess.DEVNULL,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            env=env,
            start_new_session=True,  # Ctrl-C in the terminal goes to the runner, which stops it
        )
        self.proc = proc
        ready = threading.Event()

        def read_stdout() -> None:
            assert proc.stdout is not None
            for line in proc.stdout:
                line = line.rstrip("\n")
                if not ready.is_set():
                    if line == READY:
                        ready.set()
                    else:
                        self.banner.append(line)
                else:
                    self.output.append(line)

        def read_stderr() -> None:
            assert proc.stderr is not None
            for line in proc.stderr:
                self.errors.append(line.rstrip("\n"))

        self._readers = [
            threading.Thread(target=read_stdout, name="drive-stdout"),
            threading.Thread(target=read_stderr, name="drive-stderr"),
        ]
        for reader in self._readers:
            reader.start()
        deadline = time.monotonic() + self.ready_timeout
        while not ready.wait(0.05):
            if proc.poll() is not None or time.monotonic() > deadline:
                self.stop()
                detail = self.errors[-1] if self.errors else "no output"
                raise LinkError(f"emulated drive did not start ({detail})")
        return self

    def stop(self, timeout: float = 10.0) -> int | None:
        """SIGTERM, wait up to ``timeout`` s, then SIGKILL; returns the exit status."""
        proc = self.proc
        if proc is None:
            return None
        if proc.poll() is None:
            proc.send_signal(signal.SIGTERM)
            try:
                proc.wait(timeout=timeout)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
        for reader in self._readers:
            reader.join()
        for stream in (proc.stdout, proc.stderr):
            if stream is not None:
                stream.close()
        return proc.returncode

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.stop()
