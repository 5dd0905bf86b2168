"""Check the outputs of a workflow run: every table, report and export exists and is complete.

Usage: python .ci/check_outputs.py CONFIG.yaml [WORKDIR]
"""

import sys
from pathlib import Path

import pandas as pd
import yaml


def main(config_path: str, workdir: str = ".") -> int:
    config = yaml.safe_load(Path(config_path).read_text())
    root = Path(workdir)
    materials = config["materials"]
    models = config.get("fit", {}).get("models", ["sgd", "beckmann", "ggx"])
    problems = []
    tables = ["sgd_params", "g1_params", "model_comparison"] + [
        f"{m}_params" for m in models if m != "sgd"
    ]
    for name in tables:
        path = root / "results" / "tables" / f"{name}.csv"
        if not path.exists():
            problems.append(f"missing {path}")
            continue
        df = pd.read_csv(path)
        if len(df) != 3 * len(materials):
            problems.append(f"{path}: {len(df)} rows, expected {3 * len(materials)}")
        if df.select_dtypes("number").isna().all(axis=None):
            problems.append(f"{path}: no numbers")
    for material in materials:
        report = root / "results" / "reports" / f"{material}.html"
        if not report.exists():
            problems.append(f"missing {report}")
        elif report.read_text().count("data:image/png;base64,") < 4:
            problems.append(f"{report}: fewer than 4 embedded figures")
    exports = [".fit", ".idata.nc"] + [f"_{m}.xml" for m in models if m in ("beckmann", "ggx")]
    for material in materials:
        for end in exports:
            path = root / "results" / "export" / material / f"{material}{end}"
            if not path.exists() or path.stat().st_size == 0:
                problems.append(f"missing or empty {path}")
    if not (root / "results" / "index.html").exists():
        problems.append("missing results/index.html")
    for p in problems:
        print(f"check_outputs: {p}", file=sys.stderr)
    checked = len(tables) + len(materials) * (1 + len(exports)) + 1
    print(f"check_outputs: {checked - len(problems)} passed, "
          f"{len(problems)} failed")
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main(*sys.argv[1:]))
