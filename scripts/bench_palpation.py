"""Summarise bench-palpation tables: the results table of docs/palpation-benchmark.md (one
line per strategy and phantom, the mean over seeds) and the issue's goals, as Markdown.

    python scripts/bench_palpation.py TABLE.parquet [TABLE.parquet ...]
"""

import argparse
import math
from collections import defaultdict

import pyarrow.parquet as pq

COLUMNS = [
    ("presses", "presses", 1, "{:.0f}"),
    ("simulated_time_s", "time [s]", 1, "{:.1f}"),
    ("travel_m", "travel [mm]", 1e3, "{:.0f}"),
    ("localisation_error_m", "loc. err. [mm]", 1e3, "{:.2f}"),
    ("area_error", "area err.", 1, "{:+.2f}"),
    ("iou", "IoU", 1, "{:.2f}"),
    ("symmetric_difference_m2", "sym. diff. [mm2]", 1e6, "{:.1f}"),
    ("sensitivity", "sens.", 1, "{:.3f}"),
    ("specificity", "spec.", 1, "{:.3f}"),
    ("false_inclusions", "false incl.", 1, "{:.1f}"),
    ("missed", "missed", 1, "{:.1f}"),
]


def mean(values):
    v = [x for x in values if x is not None and not (isinstance(x, float) and math.isnan(x))]
    return sum(v) / len(v) if v else None


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("tables", nargs="+")
    args = ap.parse_args()
    rows = [r for t in args.tables for r in pq.read_table(t).to_pylist()]
    groups = defaultdict(list)
    for r in rows:
        groups[(r["in.strategy"], r["in.phantom"])].append(r)
    print("| strategy | phantom | seeds | " + " | ".join(c[1] for c in COLUMNS) + " |")
    print("|---" * (3 + len(COLUMNS)) + "|")
    for (s, p), rs in groups.items():
        cells = []
        for key, _, scale, fmt in COLUMNS:
            m = mean([r.get(f"out.{key}") for r in rs])
            cells.append("-" if m is None else fmt.format(m * scale))
        print(f"| {s} | {p} | {len(rs)} | " + " | ".join(cells) + " |")
    print()
    print(
        "| strategy | set | runs | presses | loc. err. [mm] | IoU | sens. | spec. | "
        "false incl. | wall time [s] |"
    )
    print("|---" * 10 + "|")
    by = defaultdict(list)
    for r in rows:
        single3 = r["in.set"] == "single" and "-r2" not in r["in.phantom"]  # ratio >= 3
        by[(r["in.strategy"], r["in.set"])].append(r)
        if single3:
            by[(r["in.strategy"], "single >= 3x")].append(r)
    for (s, group), rs in sorted(by.items()):
        loc = mean([r.get("out.localisation_error_m") for r in rs])
        cells = [
            f"{mean([r['out.presses'] for r in rs]):.1f}",
            "-" if loc is None else f"{loc * 1e3:.2f}",
            *(
                "-" if (m := mean([r.get(f"out.{k}") for r in rs])) is None else f"{m:.3f}"
                for k in ("iou", "sensitivity", "specificity")
            ),
            f"{sum(r.get('out.false_inclusions') or 0 for r in rs)}",
            f"{sum(r['wall_time_s'] for r in rs):.0f}",
        ]
        print(f"| {s} | {group} | {len(rs)} | " + " | ".join(cells) + " |")
    print(f"\ntotal wall time of the runs: {sum(r['wall_time_s'] for r in rows):.0f} s")


if __name__ == "__main__":
    main()
