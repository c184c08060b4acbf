"""Tests for locoadapt.io: atomic writes and one-line JSON read errors."""

from __future__ import annotations

import errno
import json
import os
import re
import signal
import socket

import pytest

from locoadapt import io
from locoadapt.errors import OutputError, UserError
from locoadapt.learn import checkpoint as ck


def test_failed_serialisation_leaves_old_file(tmp_path):
    ck.save_checkpoint(tmp_path, {"iteration": 1})
    before = (tmp_path / "checkpoint.json").read_bytes()
    with pytest.raises(TypeError):
        ck.save_checkpoint(tmp_path, {"iteration": 2, "bad": object()})
    with pytest.raises(ValueError):
        ck.save_checkpoint(tmp_path, {"iteration": 2, "bad": float("nan")})
    assert (tmp_path / "checkpoint.json").read_bytes() == before
    assert ck.load_checkpoint(tmp_path) == {"iteration": 1}
    assert sorted(os.listdir(tmp_path)) == ["checkpoint.json"]  # no temp files left


def test_failed_write_leaves_old_file(tmp_path, monkeypatch):
    ck.save_checkpoint(tmp_path, {"iteration": 1})

    def boom(src, dst):
        raise OSError("disk full")

    monkeypatch.setattr(io.os, "replace", boom)
    with pytest.raises(OSError, match="disk full"):
        ck.save_checkpoint(tmp_path, {"iteration": 2})
    monkeypatch.undo()
    assert ck.load_checkpoint(tmp_path) == {"iteration": 1}
    assert sorted(os.listdir(tmp_path)) == ["checkpoint.json"]


def test_save_json_atomic_and_load_json(tmp_path):
    p = io.save_json_atomic(tmp_path / "sub" / "x.json", {"a": 1})
    assert io.load_json(p, what="config") == {"a": 1}


@pytest.mark.parametrize(
    ("content", "match"),
    [
        ("{not json", r"is not valid JSON \(line 1"),
        ("[1, 2]", "must contain a JSON object, got list"),
        ('{"a": NaN}', "is not valid JSON"),
    ],
)
def test_load_json_errors(tmp_path, content, match):
    p = tmp_path / "bad.json"
    p.write_text(content)
    with pytest.raises(UserError, match=match) as exc:
        io.load_json(p, what="settings")
    msg = str(exc.value)
    assert msg.startswith("settings file ") and "bad.json" in msg and "\n" not in msg


def test_load_json_missing(tmp_path):
    with pytest.raises(UserError, match=r"checkpoint file .*missing\.json not found"):
        io.load_json(tmp_path / "missing.json", what="checkpoint")


def test_load_json_binary(tmp_path):
    p = tmp_path / "bin.json"
    p.write_bytes(b"\xff\xfe\x00")
    with pytest.raises(UserError, match="bin.json"):
        io.load_json(p, what="checkpoint")


def test_atomic_writer_keeps_old_content_on_error(tmp_path):
    p = io.write_text_atomic(tmp_path / "a.csv", "old\n")
    with pytest.raises(KeyboardInterrupt):
        with io.atomic_writer(p) as f:
            f.write("half a ")
            raise KeyboardInterrupt
    assert p.read_text() == "old\n"
    assert sorted(os.listdir(tmp_path)) == ["a.csv"]


def test_load_json_folder_and_deep_nesting(tmp_path):
    with pytest.raises(UserError, match="is a folder"):
        io.load_json(tmp_path, what="weights")
    deep = tmp_path / "deep.json"
    deep.write_text("[" * 100_000 + "]" * 100_000)
    with pytest.raises(UserError, match="deep.json"):
        io.load_json(deep, what="weights")


# --- round 2 (issue 22): hostile input files, failing writes, signals --------------------

def test_read_input_refuses_what_is_not_a_regular_file(tmp_path):
    fifo = tmp_path / "fifo.json"
    os.mkfifo(fifo)                      # no writer: reading it would block forever
    with pytest.raises(UserError, match="is a FIFO"):
        io.load_json(fifo, what="weights")
    with pytest.raises(UserError, match="is a character device"):
        io.load_json("/dev/zero", what="weights")
    sock = socket.socket(socket.AF_UNIX)
    sock.bind(str(tmp_path / "s.json"))
    sock.close()
    with pytest.raises(UserError, match="is a socket"):
        io.read_input(tmp_path / "s.json", "sweep")


def test_read_input_size_cap_per_format(tmp_path):
    p = tmp_path / "big.json"
    p.write_text('{"a": "' + "x" * 5000 + '"}')
    assert io.read_input(p, "weights")
    with pytest.raises(UserError, match="more than the 4 kB a layout file may have"):
        io.read_input(p, "layout", max_bytes=4096)
    assert io.MAX_INPUT_BYTES["course layout"] == 4 << 20


@pytest.mark.parametrize(("text", "field"), [
    ('{"a": 1, "a": 2}', "'a'"),
    ('{"a": {"b": [1, {"c": 1, "c": 1}]}}', "'a.b[1].c'"),
    ('{"x": [{"y": 1}, {"z": 1, "z": 2}]}', "'x[1].z'"),
])
def test_duplicate_keys_are_refused_naming_the_field(tmp_path, text, field):
    p = tmp_path / "d.json"
    p.write_text(text)
    with pytest.raises(UserError, match=re.escape(f"field {field}: given twice")):
        io.load_json(p, what="weights")


@pytest.mark.parametrize(("value", "field"), [
    ("1" + "0" * 400, "'a'"), ("-" + "9" * 309, "'a'"), ("1e999", "'a'"),
])
def test_numbers_beyond_float_range_are_refused(tmp_path, value, field):
    p = tmp_path / "n.json"
    p.write_text(f'{{"a": {value}, "b": 1e308}}')
    with pytest.raises(UserError, match=f"field {field}: expected a number within the range"):
        io.load_json(p, what="weights")
    p.write_text('{"b": 1e308, "c": ' + "9" * 300 + "}")
    assert io.load_json(p, what="weights")["b"] == 1e308


def test_a_write_that_fails_removes_its_temporary_file(tmp_path, monkeypatch):
    def enospc(fd):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(io.os, "fsync", enospc)
    with pytest.raises(OutputError, match=r"cannot write .*x.json \(No space left on device\)"):
        io.save_json_atomic(tmp_path / "x.json", {"a": 1})
    monkeypatch.undo()
    assert os.listdir(tmp_path) == []


def test_lock_file_is_never_followed(tmp_path):
    from locoadapt.paths import LOCK_NAME, OutputLock

    target = tmp_path / "precious.txt"
    target.write_text("keep\n")
    for link_to in (target, tmp_path / "created-by-link"):
        out = tmp_path / f"out-{link_to.name}"
        out.mkdir()
        (out / LOCK_NAME).symlink_to(link_to)
        with pytest.raises(UserError, match="symbolic link"):
            OutputLock(out).acquire()
        assert (out / LOCK_NAME).is_symlink()
    assert target.read_text() == "keep\n" and not (tmp_path / "created-by-link").exists()


def test_sigterm_is_held_back_while_outputs_are_written(tmp_path):
    from locoadapt import signals

    signal.signal(signal.SIGTERM, signal.SIG_IGN)    # as an earlier in-process run leaves it
    signals.install()
    try:
        with pytest.raises(KeyboardInterrupt):
            with io.deferred_interrupts():
                os.kill(os.getpid(), signal.SIGTERM)
                io.save_json_atomic(tmp_path / "a.json", {"a": 1})
                io.save_json_atomic(tmp_path / "b.json", {"b": 2})
        assert json.loads((tmp_path / "b.json").read_text()) == {"b": 2}
        assert signals.received() == signal.SIGTERM and signals.exit_status() == 143
    finally:
        signal.signal(signal.SIGTERM, signal.SIG_DFL)
        signal.signal(signal.SIGHUP, signal.SIG_DFL)
        signal.signal(signal.SIGINT, signal.default_int_handler)


def test_an_interrupted_in_process_command_gives_the_callers_handlers_back(monkeypatch):
    """``main()`` called in-process (a test, a notebook) and stopped by Ctrl-C ignores
    further signals while it ends, then puts the caller's handlers back: a caller left
    ignoring SIGTERM and SIGHUP would pass that on to every process it starts."""
    import locoadapt.cli as cli

    def interrupted(args):
        raise KeyboardInterrupt

    before = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)}
    monkeypatch.setattr(cli, "_check_input_files", interrupted)
    assert cli.main(["evaluate", "walk"]) == 130
    assert {s: signal.getsignal(s) for s in before} == before
    assert signal.SIG_IGN not in before.values()
