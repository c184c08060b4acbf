"""``--physics-timestep`` on evaluate, course and reproduce (issue 16): parsed as ``1/N``
or a number, refused (one line, exit 2) where it does not divide the control tick, and
applied: an evaluation at 1/240 s runs 4 substeps a tick and says so in its output.

The refusals run the command line's :func:`~locoadapt.cli.main` in this process (what
``locoadapt`` runs, without a new interpreter's start-up per case): its exit status,
whether argparse's own or main's, and its stderr."""

import json

import pytest

from locoadapt.cli import main


def _refused(argv, capsys) -> tuple[int, str]:
    """``main(argv)``'s exit status and stderr; an exception escaping it fails the test
    (the traceback a user would see)."""
    try:
        code = main(argv)
    except SystemExit as exc:       # argparse's own refusal
        code = exc.code
    return code, capsys.readouterr().err


@pytest.mark.parametrize("argv, needle", [
    (["course", "--physics-timestep", "1/1000"], "divides the 60 Hz control tick"),
    (["evaluate", "walk", "--physics-timestep", "abc"], "'abc'"),
    (["reproduce", "--physics-timestep=-1/480"], "got -1/480"),
    (["reproduce", "--learn", "--physics-timestep", "1/960"], "not with --learn"),
])
def test_bad_timestep_is_one_line_and_exit_2(argv, needle, tmp_path, capsys):
    code, err = _refused(argv + ["--out", str(tmp_path / "o")], capsys)
    assert code == 2, err
    lines = err.strip().splitlines()
    assert needle in lines[-1] and "Traceback" not in err
    assert not (tmp_path / "o").exists()


def test_evaluate_runs_at_the_given_timestep(tmp_path, capsys):
    out = tmp_path / "ev"
    assert main(["evaluate", "walk", "--rollouts", "1", "--threads", "1",
                 "--physics-timestep", "1/240", "--out", str(out)]) == 0
    rep = json.loads((out / "evaluation.json").read_text())
    assert rep["physics_timestep_s"] == pytest.approx(1 / 240)
    assert rep["with"]["slip_distance_m"]["mean"] is not None
    assert f"outputs in {out}" in capsys.readouterr().out


def test_evaluate_without_out_says_nothing_was_saved(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(["evaluate", "walk", "--rollouts", "1", "--threads", "1",
                 "--physics-timestep", "1/240"]) == 0
    assert "nothing was saved: --out DIR keeps evaluation.json" in capsys.readouterr().out
    assert not list(tmp_path.iterdir())


@pytest.mark.parametrize("argv, needle", [
    (["convergence-study", "{out}", "--timesteps", "1/480"], "at least two different"),
    (["convergence-study", "{out}", "--rollouts", "1"], "at least 2"),
    (["convergence-study", "{out}", "--timesteps", "1/480,1/1000"], "divides the 60 Hz"),
    (["convergence-study", "{out}", "--cycles", "0"], "--cycles"),
    (["convergence-study", "{out}", "--variant", "1/480,cone=round"], "cone: expected one of"),
    (["convergence-study", "{out}", "--variant", "1/480"], "at least one solver option"),
    (["convergence-study", "{out}", "--variant", "1/480,speed=2"], "NAME one of"),
    (["convergence-study", "{out}", "--variant", "1/7,cone=pyramidal"], "divides the 60 Hz"),
    (["cot-frequency", "{out}", "--dil-seconds", "10"], "more than 30"),
    (["cot-frequency", "{out}", "--frequencies", "0.3,-1"], "positive number"),
    (["cot-frequency", "{out}", "--course-frequencies", "0.5"], "only with --course-trials"),
    (["cot-frequency", "{out}", "--course-trials", "-1"], "course-trials"),
    (["servo-delay", "{file}"], "{file}"),
])
def test_bad_study_invocations(argv, needle, tmp_path, capsys):
    (tmp_path / "f").write_text("a file")
    subst = {"out": str(tmp_path / "o"), "file": str(tmp_path / "f")}
    code, err = _refused([a.format(**subst) for a in argv], capsys)
    assert code == 2, err
    assert needle.format(**subst) in err.strip().splitlines()[-1]
    assert "Traceback" not in err and not (tmp_path / "o").exists()
