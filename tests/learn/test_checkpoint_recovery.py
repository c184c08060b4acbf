"""The previous checkpoint is kept, and a damaged checkpoint is recovered from it; resume
of a folder without a run is an error; a checkpoint's content is validated."""

from __future__ import annotations

import json

import numpy as np
import pytest

from locoadapt.cli import main
from locoadapt.errors import UserError
from locoadapt.experiments.learn import LearnConfig, Learner
from locoadapt.learn import checkpoint as ck

CFG = LearnConfig(task="walk", iterations=3, rollouts=2, runs=1, seed=4)


def test_previous_checkpoint_is_kept(tmp_path):
    ck.save_checkpoint(tmp_path, {"iteration": 1})
    assert not (tmp_path / ck.PREVIOUS_NAME).exists()
    ck.save_checkpoint(tmp_path, {"iteration": 2})
    assert json.loads((tmp_path / ck.PREVIOUS_NAME).read_text())["iteration"] == 1
    assert ck.load_checkpoint(tmp_path) == {"iteration": 2}
    assert sorted(p.name for p in tmp_path.iterdir()) == [ck.CHECKPOINT_NAME, ck.PREVIOUS_NAME]


def test_recovering_loader(tmp_path):
    ck.save_checkpoint(tmp_path, {"iteration": 1})
    ck.save_checkpoint(tmp_path, {"iteration": 2})
    path = tmp_path / ck.CHECKPOINT_NAME
    path.write_text(path.read_text()[:10])                     # truncated after the fact
    state, note = ck.load_checkpoint_recovering(tmp_path)
    assert state == {"iteration": 1} and "checkpoint.prev.json" in note and "\n" not in note
    path.unlink()
    state, note = ck.load_checkpoint_recovering(tmp_path)
    assert state == {"iteration": 1} and "is missing" in note
    (tmp_path / ck.PREVIOUS_NAME).write_text("{")
    with pytest.raises(UserError, match="checkpoint.prev.json"):
        ck.load_checkpoint_recovering(tmp_path)
    assert ck.load_checkpoint_recovering(tmp_path / "none") == (None, None)


def test_resume_from_a_truncated_checkpoint_equals_an_uninterrupted_run(tmp_path, capsys,
                                                                       short_walk):
    """2 iterations of the short walk; the checkpoint of iteration 2 is cut, so the run
    resumes from the kept one of iteration 1 and redoes iteration 2."""
    cfg = LearnConfig(task=short_walk, iterations=2, rollouts=2, runs=1, seed=4)
    full = Learner(cfg, tmp_path / "full", threads=1)
    for _ in range(2):
        full.step()
    w_full = full.finish()
    part = Learner(cfg, tmp_path / "part", threads=1)
    part.step()
    part.step()
    path = tmp_path / "part" / ck.CHECKPOINT_NAME
    path.write_text(path.read_text()[: 200])                    # damaged: iteration 2 lost
    resumed = Learner(cfg, tmp_path / "part", threads=1, resume=True)
    assert resumed.iteration == 1 and "checkpoint.prev.json" in resumed.note
    resumed.step()
    assert np.array_equal(resumed.finish().base, w_full.base)


def test_resume_of_a_missing_run_is_an_error(tmp_path):
    with pytest.raises(UserError, match="--resume"):
        Learner(CFG, tmp_path / "nothing", threads=1, resume=True)
    assert not (tmp_path / "nothing").exists()


def test_cli_resume_note_is_one_line_on_stderr(tmp_path, capsys, short_walk):
    cfg = LearnConfig(task=short_walk, iterations=2, rollouts=2, runs=1)
    learner = Learner(cfg, tmp_path / "run", threads=1)
    learner.step()
    learner.step()
    (tmp_path / "run" / ck.CHECKPOINT_NAME).write_text("{}")
    assert main(["learn", short_walk, "--iterations", "2", "--rollouts", "2", "--runs", "1",
                 "--threads", "1", "--no-eval", "--resume", "--out",
                 str(tmp_path / "run")]) == 0
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("locoadapt: note:") and "prev" in err[0]
    assert (tmp_path / "run" / "weights.json").exists()


def test_run_config_file_is_strict(tmp_path):
    d = CFG.to_json()
    assert LearnConfig.from_json(json.loads(json.dumps(d)), "f") == CFG
    for bad, field in (({**d, "runs": True}, "runs"), ({**d, "task": "course"}, "task"),
                       ({**d, "extra": 1}, "extra"),
                       ({**d, "pibb": {**d["pibb"], "decay": 2.0}}, "pibb.decay"),
                       ({k: v for k, v in d.items() if k != "seed"}, "seed")):
        with pytest.raises(UserError, match=f"run config x: field '{field}'"):
            LearnConfig.from_json(bad, "run config x")
