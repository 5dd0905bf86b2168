"""Check the outputs of a workflow run: every table, report and export exists and is
complete, and, given the zip of ``snakemake --report``, that it holds every table and
per-material report with a caption.

Usage: python .ci/check_outputs.py CONFIG.yaml [WORKDIR] [--report REPORT.zip]
"""

import argparse
import json
import re
import sys
import zipfile
from pathlib import Path

import pandas as pd
import yaml


def report_problems(report_zip: Path, expected: list[str]) -> list[str]:
    """Problems of a ``snakemake --report`` zip: a file of ``expected`` (paths relative to
    the working directory) that is not in it or has no caption."""
    with zipfile.ZipFile(report_zip) as archive:
        html = next(n for n in archive.namelist() if n.endswith("/report.html"))
        text = archive.read(html).decode("utf-8")
    match = re.search(r"^\s*var results = (\{.*\});?\s*$", text, flags=re.MULTILINE)
    if match is None:
        return [f"{report_zip}: no results in {html}"]
    results = json.loads(match.group(1))
    problems = [f"{report_zip}: {path} missing" for path in expected if path not in results]
    problems += [f"{report_zip}: {path} has no caption" for path in expected
                 if path in results and not results[path].get("caption")]
    return problems


def main(config_path: str, workdir: str = ".", report_zip: str | None = None) -> int:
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
    n_checks = len(tables) + len(materials) * (1 + len(exports)) + 1
    if report_zip is not None:
        expected = [f"results/tables/{name}.csv"
                    for name in [*tables, "vs_published", "g1_vs_published"]]
        expected += [f"results/reports/{m}.html" for m in materials]
        problems += report_problems(Path(report_zip), expected)
        n_checks += 2 * len(expected)
    for p in problems:
        print(f"check_outputs: {p}", file=sys.stderr)
    print(f"check_outputs: {n_checks - len(problems)} passed, "
          f"{len(problems)} failed")
    return 1 if problems else 0


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("config")
    parser.add_argument("workdir", nargs="?", default=".")
    parser.add_argument("--report", help="zip written by snakemake --report")
    args = parser.parse_args()
    sys.exit(main(args.config, args.workdir, args.report))
