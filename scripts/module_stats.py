"""With and without a module: each success measure of an ``evaluate`` folder's
evaluation.json as mean +- sd over its seeded rollouts, and the Wilcoxon signed-rank test
on the seed-paired rollouts (scipy; ``zero_method="zsplit"`` keeps tied pairs, two-sided).

Usage: python scripts/module_stats.py EVAL_DIR [EVAL_DIR ...]
"""

import json
import sys
from pathlib import Path

import numpy as np
from scipy.stats import wilcoxon


def report(folder: Path) -> None:
    d = json.loads((folder / "evaluation.json").read_text())
    without = [k for k in d if k.startswith("without_")]
    for key in without:
        for name in d["with"]["success_measures"]:
            a = np.array(d["with"][name]["values"], dtype=float)
            b = np.array(d[key][name]["values"], dtype=float)
            ok = np.isfinite(a) & np.isfinite(b)
            diff = a[ok] - b[ok]
            p = (float("nan") if not np.any(diff != 0)
                 else wilcoxon(a[ok], b[ok], zero_method="zsplit").pvalue)
            print(f"{d['task']:9s} {name:20s} with {a[ok].mean():.4f} +- {a[ok].std():.4f}  "
                  f"{key} {b[ok].mean():.4f} +- {b[ok].std():.4f}  n={ok.sum()}  "
                  f"Wilcoxon p={p:.4g}")


if __name__ == "__main__":
    for arg in sys.argv[1:]:
        report(Path(arg))
