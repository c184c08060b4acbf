"""Tests for locoadapt.learn.checkpoint (atomic JSON run state)."""

from __future__ import annotations

import json
import os

import numpy as np
import pytest

from locoadapt.errors import UserError
from locoadapt.learn import checkpoint as ck
from locoadapt.learn.pibb import PIBB


def test_roundtrip(tmp_path):
    state = {"iteration": 3, "mean": [0.1, -2.5e-17, 1e300], "nested": {"a": [1, None, "x"]}}
    original = json.loads(json.dumps(state))
    path = ck.save_checkpoint(tmp_path / "run", state)
    assert path == tmp_path / "run" / "checkpoint.json"
    assert state == original  # not mutated
    assert ck.load_checkpoint(tmp_path / "run") == state
    assert json.loads(path.read_text())["format_version"] == 1


def test_absent_returns_none(tmp_path):
    assert ck.load_checkpoint(tmp_path) is None
    assert ck.load_checkpoint(tmp_path / "nope") is None


def test_pibb_state_roundtrip(tmp_path):
    es = PIBB(np.zeros(4), seed=2)
    es.tell(es.ask(), np.arange(8.0))
    ck.save_checkpoint(tmp_path, {"pibb": es.state_dict()})
    restored = PIBB.from_state_dict(ck.load_checkpoint(tmp_path)["pibb"])
    np.testing.assert_array_equal(restored.ask(), es.ask())


def test_failed_serialisation_leaves_old_file(tmp_path):
    ck.save_checkpoint(tmp_path, {"iteration": 1})
    before = (tmp_path / "checkpoint.json").read_bytes()
    with pytest.raises(UserError, match="checkpoint.json"):
        ck.save_checkpoint(tmp_path, {"iteration": 2, "bad": object()})
    with pytest.raises(UserError, match="checkpoint.json"):
        ck.save_checkpoint(tmp_path, {"iteration": 2, "bad": float("nan")})
    assert (tmp_path / "checkpoint.json").read_bytes() == before
    assert ck.load_checkpoint(tmp_path) == {"iteration": 1}
    assert sorted(os.listdir(tmp_path)) == ["checkpoint.json"]  # no temp files left


def test_failed_write_leaves_old_file(tmp_path, monkeypatch):
    ck.save_checkpoint(tmp_path, {"iteration": 1})

    def boom(src, dst):
        raise OSError("disk full")

    monkeypatch.setattr(ck.os, "replace", boom)
    with pytest.raises(OSError, match="disk full"):
        ck.save_checkpoint(tmp_path, {"iteration": 2})
    monkeypatch.undo()
    assert ck.load_checkpoint(tmp_path) == {"iteration": 1}
    assert sorted(os.listdir(tmp_path)) == ["checkpoint.json"]


def test_save_json_atomic_and_load_json(tmp_path):
    p = ck.save_json_atomic(tmp_path / "sub" / "x.json", {"a": 1})
    assert ck.load_json(p, what="config") == {"a": 1}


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
        ck.load_json(p, what="settings")
    msg = str(exc.value)
    assert msg.startswith("settings file ") and "bad.json" in msg and "\n" not in msg


def test_load_json_missing(tmp_path):
    with pytest.raises(UserError, match=r"checkpoint file .*missing\.json not found"):
        ck.load_json(tmp_path / "missing.json")


def test_load_json_binary(tmp_path):
    p = tmp_path / "bin.json"
    p.write_bytes(b"\xff\xfe\x00")
    with pytest.raises(UserError, match="bin.json"):
        ck.load_json(p)


@pytest.mark.parametrize("version", [2, None, "1", True])
def test_wrong_format_version(tmp_path, version):
    obj = {"iteration": 1} if version is None else {"iteration": 1, "format_version": version}
    (tmp_path / "checkpoint.json").write_text(json.dumps(obj))
    with pytest.raises(UserError, match="format_version"):
        ck.load_checkpoint(tmp_path)


def test_malformed_checkpoint(tmp_path):
    (tmp_path / "checkpoint.json").write_text('{"iteration": ')
    with pytest.raises(UserError, match="checkpoint file .*checkpoint.json"):
        ck.load_checkpoint(tmp_path)


def test_save_checkpoint_rejects_bad_state(tmp_path):
    with pytest.raises(UserError, match="dict"):
        ck.save_checkpoint(tmp_path, [1, 2])
    with pytest.raises(UserError, match="format_version"):
        ck.save_checkpoint(tmp_path, {"format_version": 7})
