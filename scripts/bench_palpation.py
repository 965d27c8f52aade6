"""Summarise bench-palpation tables: the results table of docs/palpation-benchmark.md (one
line per strategy and phantom, the mean over seeds) and the issue's goals, as Markdown.
Sensitivity, specificity and IoU are the best estimate's (the fitted outlines); the
``margin`` columns the margin region's (tissuesim.active.score; "-" in tables without).

    python scripts/bench_palpation.py TABLE.parquet [TABLE.parquet ...]
    python scripts/bench_palpation.py --rescore NEW.parquet TABLE.parquet ...

``--rescore``: the runs' own presses (``out.press_log``) mapped and scored again with
today's estimator (tissuesim.active.bench.score_presses), written to NEW.parquet: what a
rerun gives for a strategy whose presses do not depend on the estimator (raster, random,
gp-uncertainty, gp-ei), without the physics; with ``--half-maximum``, with the map's
half-maximum outlines instead of the fitted ones (the estimator before 2026-12-21).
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
    ("margin_sensitivity", "margin sens.", 1, "{:.3f}"),
    ("margin_specificity", "margin spec.", 1, "{:.3f}"),
    ("margin_area_m2", "margin area [mm2]", 1e6, "{:.1f}"),
    ("margin_clear", "margin clear", 1, "{:.2f}"),
    ("false_inclusions", "false incl.", 1, "{:.1f}"),
    ("missed", "missed", 1, "{:.1f}"),
    ("depth_m", "depth [mm]", 1e3, "{:.2f}"),
    ("depth_sd_m", "depth sd [mm]", 1e3, "{:.2f}"),
    ("depth_error_m", "depth err. [mm]", 1e3, "{:+.2f}"),
]


def who(row: dict) -> str:
    """A row's strategy, with its coupling unless it is the default columns (tables of
    both couplings may be given together)."""
    coupling = row.get("in.coupling") or "columns"
    return row["in.strategy"] + ("" if coupling == "columns" else f" ({coupling})")


def mean(values):
    v = [x for x in values if x is not None and not (isinstance(x, float) and math.isnan(x))]
    return sum(v) / len(v) if v else None


def rescore(rows: list[dict], out: str, fit: bool = True) -> list[dict]:
    """``rows`` with their scores from their own presses and today's estimator (``fit``
    False: its half-maximum outlines)."""
    import json
    from pathlib import Path

    from tissuesim.active.bench import score_presses
    from tissuesim.active.phantoms import phantoms
    from tissuesim.active.press import Press, PressSetup
    from tissuesim.sweep import table

    by_name = {p.name: p for p in phantoms()}
    new = []
    for r in rows:
        log = r["out.press_log"]
        presses = [Press(*p) for p in (json.loads(log) if isinstance(log, str) else log)]
        setup = PressSetup.benchmark(r.get("in.coupling") or "columns")
        scores = score_presses(presses, by_name[r["in.phantom"]], int(r["seed"]), setup, fit)
        new.append({**r, **{f"out.{k}": v for k, v in scores.items()}, "out.press_log": log})
    table.write(Path(out), new, {"command": "rescore", "fit": fit, "rows": len(new)})
    return new


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("tables", nargs="+")
    ap.add_argument("--rescore", metavar="NEW.parquet", help="score the presses again")
    ap.add_argument("--half-maximum", action="store_true", help="rescore without the fit")
    args = ap.parse_args()
    rows = [r for t in args.tables for r in pq.read_table(t).to_pylist()]
    if args.rescore:
        rows = rescore(rows, args.rescore, fit=not args.half_maximum)
    groups = defaultdict(list)
    for r in rows:
        groups[(who(r), r["in.phantom"])].append(r)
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
        "margin sens. | margin spec. | margin clear | false incl. | wall time [s] |"
    )
    print("|---" * 13 + "|")
    by = defaultdict(list)
    for r in rows:
        single3 = r["in.set"] == "single" and "-r2" not in r["in.phantom"]  # ratio >= 3
        by[(who(r), r["in.set"])].append(r)
        if single3:
            by[(who(r), "single >= 3x")].append(r)
    for (s, group), rs in sorted(by.items()):
        loc = mean([r.get("out.localisation_error_m") for r in rs])
        cells = [
            f"{mean([r['out.presses'] for r in rs]):.1f}",
            "-" if loc is None else f"{loc * 1e3:.2f}",
            *(
                "-" if (m := mean([r.get(f"out.{k}") for r in rs])) is None else f"{m:.3f}"
                for k in (
                    "iou",
                    "sensitivity",
                    "specificity",
                    "margin_sensitivity",
                    "margin_specificity",
                    "margin_clear",
                )
            ),
            f"{sum(r.get('out.false_inclusions') or 0 for r in rs)}",
            f"{sum(r['wall_time_s'] for r in rs):.0f}",
        ]
        print(f"| {s} | {group} | {len(rs)} | " + " | ".join(cells) + " |")
    depth_table(rows)
    print(f"\ntotal wall time of the runs: {sum(r['wall_time_s'] for r in rows):.0f} s")


def depth_table(rows: list[dict]) -> None:
    """Per strategy, the depth estimates' RMSE [mm] against the truth (its depth: the
    estimate less its error), on surface inclusions, buried 1-4 mm (the issue's goal) and
    all; and the fraction within two posterior sd of the truth."""
    by = defaultdict(list)
    for r in rows:
        err = r.get("out.depth_error_m")
        if err is not None and r["in.set"] == "single":
            by[who(r)].append((r["out.depth_m"] - err, err, r.get("out.depth_z")))
    if not by:
        return
    print()
    print(
        "| strategy | inclusions | depth RMSE [mm]: surface | buried 1-4 mm | all | within 2 sd |"
    )
    print("|---" * 6 + "|")

    def rmse(v):
        return "-" if not v else f"{math.sqrt(sum(e * e for e in v) / len(v)) * 1e3:.2f}"

    for s, vs in sorted(by.items()):
        surface = [e for t, e, _ in vs if t == 0]
        buried = [e for t, e, _ in vs if 1e-3 - 1e-12 <= t <= 4e-3 + 1e-12]
        within = [abs(z) <= 2 for _, _, z in vs if z is not None]
        frac = f"{sum(within) / len(within):.2f}" if within else "-"
        print(
            f"| {s} | {len(vs)} | {rmse(surface)} ({len(surface)}) | {rmse(buried)} "
            f"({len(buried)}) | {rmse([e for _, e, _ in vs])} | {frac} |"
        )


if __name__ == "__main__":
    main()
