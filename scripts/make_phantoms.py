"""Write the palpation benchmark's phantoms: tissuesim/data/phantoms/ (TOML maps, the
gradient's image, manifest.toml and the README table), reproducibly from their seeds.

Every phantom is a tissue map (docs/tissue-maps.md) on the Table 4.6 beef-liver set with
its own seed: the seed draws the inclusions' centres (and an irregular outline's radii)
with ``numpy.random.default_rng(seed)``; sizes, stiffness ratios and depths are fixed
by the benchmark's design (docs/palpation-benchmark.md). Run it again and the files come
out byte for byte the same.

    python scripts/make_phantoms.py [--out tissuesim/data/phantoms]
"""

import argparse
import math
from pathlib import Path

import numpy as np

VERSION = 1
BASE = "beef-liver-nonlinear-specific"
ROOT = Path(__file__).resolve().parents[1]

ZHANG = "Zhang et al. 2020, World J Gastroenterol 26:7416 ((3.29 / 1.15)^2 = 8.2)"
SAMANI_MID = "Samani et al. 2007, Phys Med Biol 52:1565 (malignant 3-6 fold, middle)"
SAMANI_LOW = "Samani et al. 2007, Phys Med Biol 52:1565 (malignant 3-6 fold, lower end)"
SAMANI_FA = "Samani et al. 2007, Phys Med Biol 52:1565 (fibroadenoma about 2 fold)"
SAMANI_IDC = "Samani et al. 2007, Phys Med Biol 52:1565 (high-grade IDC up to 13 fold)"
RATIOS = {8.2: ZHANG, 4.5: SAMANI_MID, 3.0: SAMANI_LOW, 2.0: SAMANI_FA, 10.0: SAMANI_IDC}

GRADIENT_SCALE = 1.5
"""Stiffness at the stiff edge of the gradient phantom over the base's (our choice: a
smooth 50 % rise across the 20 mm patch, no lesion; it tests false alarms)."""

# name, set, seed, inclusions: (shape, diameter [mm], ratio, depth [mm])
DESIGN = [
    ("uniform", "none", 100, []),
    ("gradient", "none", 101, "gradient"),
    ("single-d4-r8.2", "single", 1, [("disc", 4, 8.2, 0)]),
    ("single-d2-r8.2", "single", 2, [("disc", 2, 8.2, 0)]),
    ("single-d6-r4.5", "single", 3, [("disc", 6, 4.5, 0)]),
    ("single-d10-r3", "single", 4, [("disc", 10, 3.0, 0)]),
    ("single-d4-r2", "single", 5, [("disc", 4, 2.0, 0)]),
    ("single-d4-r10", "single", 6, [("disc", 4, 10.0, 0)]),
    ("single-d6-r8.2-z3", "single", 7, [("disc", 6, 8.2, 3)]),
    ("single-d6-r8.2-z6", "single", 8, [("disc", 6, 8.2, 6)]),
    ("single-irregular-d6-r4.5", "single", 9, [("irregular", 6, 4.5, 0)]),
    ("single-ellipse-d6-r3", "single", 10, [("ellipse", 6, 3.0, 0)]),
    ("two-d4", "multi", 11, [("disc", 4, 8.2, 0), ("disc", 4, 4.5, 0)]),
    (
        "three-d3-4",
        "multi",
        12,
        [("disc", 4, 8.2, 0), ("disc", 3, 4.5, 0), ("irregular", 4, 3.0, 0)],
    ),
]

CENTRE_RANGE = 3.0
"""[mm] centres are drawn uniformly within +-3 mm of the patch centre (the scan covers
+-6 mm), at least (r1 + r2 + 1.5 mm) apart."""


def mm(v: float) -> str:
    return f'"{v:.3f}mm"'.replace(".000mm", "mm")


def centres(rng, radii) -> list[tuple[float, float]]:
    for _ in range(10000):
        c = [
            tuple(float(v) for v in rng.uniform(-CENTRE_RANGE, CENTRE_RANGE, 2).round(2))
            for _ in radii
        ]
        ok = all(
            math.dist(c[i], c[j]) >= radii[i] + radii[j] + 1.5
            for i in range(len(c))
            for j in range(i)
        )
        if ok:
            return c
    raise RuntimeError("no placement found")


def region(k: int, shape: str, d: float, ratio: float, depth: float, c, rng) -> str:
    lines = ["[[region]]", f'name = "inclusion {k + 1}"']
    r = d / 2
    if shape == "disc":
        lines += ['shape = "disc"', f"center = [{mm(c[0])}, {mm(c[1])}]", f"radius = {mm(r)}"]
    elif shape == "ellipse":  # 2:1, area of a disc of diameter d
        a, b = r * math.sqrt(2), r / math.sqrt(2)
        ang = round(float(rng.uniform(0, 180)), 1)
        lines += [
            'shape = "ellipse"',
            f"center = [{mm(c[0])}, {mm(c[1])}]",
            f"semi_axes = [{mm(a)}, {mm(b)}]",
            f'angle = "{ang:g}deg"',
        ]
    else:  # irregular: 9 vertices, radii 0.6..1.3 of r, scaled to the disc's area
        phi = np.sort(rng.uniform(0, 2 * math.pi, 9))
        rho = rng.uniform(0.6, 1.3, 9)
        area = 0.5 * np.sum(rho * np.roll(rho, -1) * np.sin(np.roll(phi, -1) - phi))
        rho *= math.sqrt(math.pi / area) * r
        verts = ", ".join(
            f"[{mm(c[0] + q * math.cos(p))}, {mm(c[1] + q * math.sin(p))}]"
            for q, p in zip(rho, phi, strict=True)
        )
        lines += ['shape = "polygon"', f"vertices = [{verts}]"]
    lines += [f"stiffness_scale = {ratio:g}", f'source = "{RATIOS[ratio]}"', 'transition = "0.5mm"']
    if depth:
        lines.append(f"depth = {mm(depth)}")
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=str(ROOT / "tissuesim" / "data" / "phantoms"))
    args = ap.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    manifest = [
        f"# The palpation benchmark's phantoms (version {VERSION}); written by",
        "# scripts/make_phantoms.py: do not edit by hand.",
        f"version = {VERSION}",
        "",
    ]
    table = []
    for name, group, seed, incl in DESIGN:
        rng = np.random.default_rng(seed)
        head = [
            f"# Palpation benchmark phantom {name!r} (version {VERSION}, seed {seed}),",
            "# written by scripts/make_phantoms.py. Format: docs/tissue-maps.md.",
            f'base = "{BASE}"',
        ]
        blocks, rows = [], []
        if incl == "gradient":
            ramp = np.tile(np.linspace(0.0, 1.0, 64), (8, 1))
            np.save(out / "gradient.npy", ramp)
            blocks.append(
                "\n".join(
                    [
                        "[[region]]",
                        'name = "gradient"',
                        'shape = "image"',
                        'file = "gradient.npy"',
                        f"stiffness_scale = {GRADIENT_SCALE:g}",
                        'source = "synthetic: 1x to 1.5x across the patch along x (not a lesion)"',
                    ]
                )
            )
            rows.append(("gradient (not an inclusion)", "-", "1-1.5 along x", "-", "-"))
        elif incl:
            cs = centres(rng, [d / 2 for _, d, _, _ in incl])
            for k, ((shape, d, ratio, depth), c) in enumerate(zip(incl, cs, strict=True)):
                blocks.append(region(k, shape, d, ratio, depth, c, rng))
                rows.append((shape, f"{d:g}", f"{ratio:g}", f"{depth:g}", f"({c[0]:g}, {c[1]:g})"))
        text = "\n".join(head) + "\n" + "".join("\n" + b + "\n" for b in blocks)
        (out / f"{name}.toml").write_text(text)
        manifest += [
            "[[phantom]]",
            f'name = "{name}"',
            f'set = "{group}"',
            f"seed = {seed}",
            f"inclusions = {len(incl) if isinstance(incl, list) else 0}",
            "",
        ]
        for k, row in enumerate(rows or [("none", "-", "-", "-", "-")]):
            table.append(
                (name if k == 0 else "", group if k == 0 else "", str(seed) if k == 0 else "", *row)
            )
    (out / "manifest.toml").write_text("\n".join(manifest))
    readme = [
        f"# Palpation benchmark phantoms (version {VERSION})",
        "",
        "Written by `scripts/make_phantoms.py` (do not edit by hand; change the script and",
        "bump its VERSION). Base: the Table 4.6 beef-liver set; every inclusion has a 0.5 mm",
        "edge; coordinates [mm] from the patch centre (20 x 20 mm patch). Ratios: 8.2 Zhang",
        "et al. 2020; 2, 3, 4.5 and 10 Samani et al. 2007 (docs/inclusions.md section 2).",
        "Diameter: of the disc, or of the disc of the same area (ellipse 2:1, irregular",
        "9-gon). Depth: of the inclusion's top under healthy tissue. The ground truth an",
        "estimate is scored against: the regions named `inclusion *` (the gradient is not",
        "one). Benchmark and metrics: docs/palpation-benchmark.md.",
        "",
        "| phantom | set | seed | shape | diameter [mm] | ratio | depth [mm] | centre [mm] |",
        "|---|---|---|---|---|---|---|---|",
        *("| " + " | ".join(r) + " |" for r in table),
        "",
    ]
    (out / "README.md").write_text("\n".join(readme))
    print(f"wrote {len(DESIGN)} phantoms to {out}")


if __name__ == "__main__":
    main()
