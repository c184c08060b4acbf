"""The README's claim table is the one rendered from the run's claims.json (kept in
docs/reproduce_claims.json by ``locoadapt reproduce --update-readme``): no hand wording."""

from pathlib import Path

from locoadapt.experiments import stats as st
from locoadapt.experiments.reproduce import (
    PAPER_CLAIMS,
    README_CLAIMS_COPY,
    read_claims,
    readme_table,
    render_table,
)

ROOT = Path(__file__).resolve().parents[2]


def test_readme_table_is_generated_from_the_claims_file():
    table = read_claims(ROOT / README_CLAIMS_COPY)
    assert readme_table((ROOT / "README.md").read_text()) == render_table(table)
    assert [r["key"] for r in table["claims"]] == [c.key for c in PAPER_CLAIMS]
    assert all(r["verdict"] in st.VERDICTS for r in table["claims"])
    assert not table["quick"] and table["trials"] >= 10
