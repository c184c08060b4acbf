"""A ``--ray`` address where something listens that is not a Ray head (another service,
a port that accepts and says nothing): Ray itself retries it for minutes and prints its
own log lines; the back end's probe (an HTTP/2 preface, which a Ray head's gRPC server
answers at once) refuses it with one line within its timeout, before Ray is imported."""

from __future__ import annotations

import os
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from locoadapt.errors import UserError
from locoadapt.parallel.ray_backend import CONNECT_TIMEOUT_S, _check_reachable

SRC = Path(__file__).resolve().parents[2] / "src"


@pytest.fixture
def silent_listener():
    """A TCP port that accepts connections and never says anything."""
    server = socket.socket()
    server.bind(("127.0.0.1", 0))
    server.listen(8)
    held: list[socket.socket] = []
    stop = threading.Event()

    def serve() -> None:
        server.settimeout(0.2)
        while not stop.is_set():
            try:
                held.append(server.accept()[0])
            except OSError:
                continue

    t = threading.Thread(target=serve, daemon=True)
    t.start()
    yield f"127.0.0.1:{server.getsockname()[1]}"
    stop.set()
    t.join()
    for c in held:
        c.close()
    server.close()


def test_a_listener_that_is_not_ray_is_refused_quickly(silent_listener):
    t0 = time.monotonic()
    with pytest.raises(UserError, match="not a Ray head"):
        _check_reachable(silent_listener)
    assert time.monotonic() - t0 < CONNECT_TIMEOUT_S + 5


def test_the_command_line_prints_one_line(silent_listener, tmp_path):
    proc = subprocess.run([sys.executable, "-m", "locoadapt.cli", "sweep", "--ray",
                           silent_listener, "--out", str(tmp_path / "out")],
                          capture_output=True, text=True, timeout=120,
                          env={**os.environ, "PYTHONPATH": str(SRC)})
    err = proc.stderr.strip()
    assert proc.returncode == 2 and len(err.splitlines()) == 1, err
    assert "not a Ray head" in err and "Traceback" not in err
    assert not (tmp_path / "out").exists()
