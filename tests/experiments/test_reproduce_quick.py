"""``locoadapt reproduce --quick``: the whole pipeline end to end, small (as CI runs it),
then judged again from its data.json, and its claim table rendered into a README.

Size: --quick's 4 controllers x 2 trials on the quick course (3 m straight, 165 s limit;
:func:`~locoadapt.experiments.reproduce.quick_course`), at 1/480 s physics
(``--physics-timestep``, which every course figure of the report follows) rather than the
robot's 1/960 s: this tests the pipeline, not the physics, and costs 57 s of CPU instead of
145 s (measured alone, one run each). Enough: every claim, figure and table is still
produced from real trials, and the DIL still walks all of its phases. The adopted timestep's
figures are tested where they are the subject (tests/test_physics_timestep.py,
tests/experiments/test_convergence.py)."""

import json

from locoadapt.cli import main
from locoadapt.experiments import stats as st
from locoadapt.experiments.reproduce import (
    README_BEGIN,
    README_END,
    ReproduceConfig,
    readme_table,
    rejudge,
    render_table,
)
from locoadapt.learn.weights import shipped_weights_dir

PIPELINE_TIMESTEP = "1/480"
"""The physics timestep of this pipeline test (see the module docstring)."""


def test_reproduce_quick(tmp_path, capsys):
    out = tmp_path / "rep"
    assert main(["reproduce", "--quick", "--physics-timestep", PIPELINE_TIMESTEP,
                 "--out", str(out)]) == 0
    report = (out / "report.md").read_text()
    assert "shipped with locoadapt" in report
    for claim in ("CoT lowest with the DIL", "tracking error 0.30 Hz < DIL < 1.6 Hz",
                  "heading error lowest with the DIL", "stuck on the steps", "Holm",
                  "Wilcoxon signed-rank", "frequency-matched", "Within-trial frequency"):
        assert claim in report
    summary = json.loads((out / "course" / "summary.json").read_text())
    assert set(summary) == {"0.30 Hz", "DIL", "1.60 Hz", "matched"}
    assert all(len(summary[k]["course"]["cost_of_transport"]["values"]) == 2 for k in summary)
    assert {"settled straight", "steering", "steps"} <= set(summary["DIL"])
    assert all(summary[k]["variation"] == summary["DIL"]["variation"] for k in summary)
    for fig in ("fig4.png", "course/fig3_dil.png"):
        assert (out / fig).stat().st_size > 10_000
    assert "using the shipped weights" in capsys.readouterr().out
    timing = json.loads((out / "timing.json").read_text())
    names = [p["phase"] for p in timing["phases"]]
    assert [n.split(" (")[0] for n in names if n.startswith("course:")] == [
        "course: 0.30 Hz", "course: DIL", "course: 1.60 Hz", "course: matched"]
    assert all(p["wall_s"] > 0 and p["cpu_s"] >= 0 for p in timing["phases"])
    assert "## Where the time goes" in report and names[0] in report
    table = json.loads((out / "claims.json").read_text())
    assert len(table["claims"]) == 9 and all(r["verdict"] in st.VERDICTS
                                             for r in table["claims"])
    assert render_table(table) in report
    # judged again from data.json (no simulation): the same claim table
    rejudge(ReproduceConfig(out=out, quick=True, physics_timestep_s=1 / 480))
    assert json.loads((out / "claims.json").read_text()) == table
    # run again with the same weights given as a folder: the saved trials are reused (the
    # key names the weights by their values), and the report names the weights given
    capsys.readouterr()
    assert main(["reproduce", "--quick", "--physics-timestep", PIPELINE_TIMESTEP,
                 "--weights", str(shipped_weights_dir()), "--out", str(out)]) == 0
    assert "are reused" in capsys.readouterr().out
    assert json.loads((out / "claims.json").read_text()) == table
    assert f"given ({shipped_weights_dir()})" in (out / "report.md").read_text()
    assert not (out / "timing.json").read_text().count("course: DIL")
    # the README's table, rendered from claims.json between the markers
    readme = tmp_path / "README.md"
    readme.write_text(f"intro\n{README_BEGIN}\n{README_END}\nend\n")
    assert main(["reproduce", "--out", str(out), "--update-readme", str(readme)]) == 0
    assert readme_table(readme.read_text()) == render_table(table)


def test_update_readme_bad_input(tmp_path, capsys):
    readme = tmp_path / "README.md"
    readme.write_text("no markers\n")
    assert main(["reproduce", "--out", str(tmp_path / "none"), "--update-readme",
                 str(readme)]) == 2
    err = capsys.readouterr().err
    assert "claims.json" in err and "not found" in err and len(err.strip().splitlines()) == 1
    (tmp_path / "claims.json").write_text(json.dumps({"format": "locoadapt-claims-1",
                                                      "claims": []}))
    assert main(["reproduce", "--out", str(tmp_path), "--update-readme", str(readme)]) == 2
    assert "markers" in capsys.readouterr().err
    assert readme.read_text() == "no markers\n"
    assert main(["reproduce", "--out", str(tmp_path), "--update-readme",
                 str(tmp_path / "missing.md")]) == 2
    assert "--update-readme" in capsys.readouterr().err
