"""``locoadapt ... | head``: when the reader of stdout has gone, the command ends quietly
(exit 141, 128 + SIGPIPE, as the shell reports a program ended by a closed pipe), with no
traceback and no "Exception ignored" on stderr."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
ENV = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT / "src"),
                                                    os.environ.get("PYTHONPATH", "")])}


def _into_a_closed_pipe(*argv: str) -> subprocess.CompletedProcess:
    r, w = os.pipe()
    os.close(r)                          # the reader has quit before the first line
    try:
        return subprocess.run([sys.executable, "-m", "locoadapt.cli", *argv], stdout=w,
                              stderr=subprocess.PIPE, text=True, env=ENV, timeout=600)
    finally:
        os.close(w)


@pytest.mark.parametrize("argv, code", [(("--help",), 0), (("run", "--seconds", "1.5"), 141)],
                         ids=["help", "run"])
def test_a_closed_pipe_ends_quietly(argv, code):
    """(argparse drops a failed write of its help text itself: that one exits 0.)"""
    proc = _into_a_closed_pipe(*argv)
    assert proc.returncode == code, (proc.returncode, proc.stderr[-2000:])
    assert proc.stderr == "", proc.stderr[-2000:]
