"""Population identification: many measured specimens fitted in one sweep.

For each model and each material of a ``[population]`` spec (docs/sweeps.md):

- every specimen is fitted alone (its own curves);
- the material's specimens are fitted pooled (one parameter set for all their curves);
- the spread of the specimens' own parameters (mean, standard deviation, coefficient of
  variation, range) is set beside the pooled set, with each specimen's error under its own
  fit and under the pooled one: a pooled error close to the specimen's own says the
  specimens differ little beyond noise.

Each fit is one task of the sweep engine (local processes or Ray), through the public
fitting functions only (:func:`tissuesim.fit.prepare`, :func:`tissuesim.fit.fit`).
"""

import glob
import hashlib
import json
import statistics
from pathlib import Path

from tissuesim.errors import TissueSimError
from tissuesim.sweep.task import RunResult, SpecError, Task, derive_seed

RUNNER = "tissuesim.population:run_fit"
KEYS = ("model", "optimizer", "cost", "starts", "ideal_step", "materials")
DEFAULTS = {"optimizer": "lsq", "cost": None, "starts": 4, "ideal_step": False}
_GLOB = set("*?[")


def _specimens(materials: dict, folder: Path) -> list[tuple[str, str, list[str]]]:
    """(material, specimen, curve paths relative to ``folder``) of ``materials``.

    An entry is a file or a glob (each file one specimen, named by its stem) or a table
    ``{specimen = "A1", curves = [...]}`` (one specimen, several curves).
    """
    out = []
    if not isinstance(materials, dict) or not materials:
        raise SpecError("[population.materials]: name at least one material = [curve files]")
    for material, entries in materials.items():
        if not isinstance(entries, list) or not entries:
            raise SpecError(f"material {material!r}: a list of curve files (or globs)")
        found: dict[str, list[str]] = {}
        for entry in entries:
            if isinstance(entry, dict):
                name, curves = entry.get("specimen"), entry.get("curves")
                if (
                    set(entry) != {"specimen", "curves"}
                    or not isinstance(name, str)
                    or not (
                        isinstance(curves, list)
                        and curves
                        and all(isinstance(c, str) for c in curves)
                    )
                ):
                    raise SpecError(
                        f'material {material!r}: write {{specimen = "NAME", curves = [...]}}'
                    )
                pairs = [(name, [_file(folder, c) for c in curves])]
            elif isinstance(entry, str):
                pairs = [(Path(p).stem, [p]) for p in _files(folder, entry)]
            else:
                raise SpecError(f"material {material!r}: {entry!r} is not a file name")
            for name, curves in pairs:
                if name in found:
                    raise SpecError(f"material {material!r}: two specimens named {name!r}")
                found[name] = curves
        out += [(material, name, curves) for name, curves in found.items()]
    return out


def _file(folder: Path, name: str) -> str:
    if not (folder / name).is_file():
        raise SpecError(f"{name}: no such curve file")
    return name


def _files(folder: Path, pattern: str) -> list[str]:
    if not _GLOB & set(pattern):
        return [_file(folder, pattern)]
    matched = sorted(glob.glob(pattern, root_dir=folder))
    matched = [m for m in matched if (folder / m).is_file()]
    if not matched:
        raise SpecError(f"{pattern}: matches no file")
    return matched


def _digest(folder: Path, name: str) -> str:
    """SHA-256 of a curve file: an edited file is a new run, never a stale row."""
    return hashlib.sha256((folder / name).read_bytes()).hexdigest()


def tasks(raw: dict, folder: Path, seed: int) -> tuple[list[Task], tuple[str, ...]]:
    """The fits a ``[population]`` table asks for: per model, every specimen alone, then
    each material with two or more specimens pooled."""
    from tissuesim.rheology import model_class

    if not isinstance(raw, dict):
        raise SpecError("[population]: a table")
    for key in raw:
        if key not in KEYS:
            raise SpecError(f"[population] unknown key {key!r} (known: {', '.join(KEYS)})")
    models = raw.get("model", "nonlinear-wiechert")
    models = models if isinstance(models, list) else [models]
    for m in models:
        if not isinstance(m, str):
            raise SpecError(f"[population] model: a model name, got {m!r}")
        try:
            model_class(m)
        except TissueSimError as exc:
            raise SpecError(f"[population] {exc}") from None
    opts = {k: raw.get(k, v) for k, v in DEFAULTS.items()}
    if opts["optimizer"] not in ("lsq", "nm"):
        raise SpecError(f"[population] optimizer: 'lsq' or 'nm', got {opts['optimizer']!r}")
    if opts["cost"] not in (None, "wls", "rmse"):
        raise SpecError(f"[population] cost: 'wls' or 'rmse', got {opts['cost']!r}")
    starts = opts["starts"]
    if isinstance(starts, bool) or not isinstance(starts, int) or starts < 1:
        raise SpecError(f"[population] starts: a whole number >= 1, got {starts!r}")
    if not isinstance(opts["ideal_step"], bool):
        raise SpecError("[population] ideal_step: true or false")
    specimens = _specimens(raw.get("materials"), folder)
    digests = {c: _digest(folder, c) for _, _, curves in specimens for c in curves}

    out: list[Task] = []

    def add(inputs: dict, label: str) -> None:
        s = derive_seed(seed, inputs)
        out.append(Task(RUNNER, inputs, s, len(out), str(folder), label))

    for model in models:
        for material, name, curves in specimens:
            inputs = {
                "fit": "specimen",
                "model": model,
                "material": material,
                "specimen": name,
                "curves": curves,
                "sha256": [digests[c] for c in curves],
                **opts,
            }
            add(inputs, f"{model}: {material} specimen {name}")
        for material in dict.fromkeys(m for m, _, _ in specimens):
            members = [(n, c) for m, n, cs in specimens if m == material for c in cs]
            if len({n for n, _ in members}) < 2:
                continue  # one specimen: its pooled fit is its own
            curves = [c for _, c in members]
            inputs = {
                "fit": "pooled",
                "model": model,
                "material": material,
                "specimen": None,
                "curves": curves,
                "specimens": [n for n, _ in members],
                "sha256": [digests[c] for c in curves],
                **opts,
            }
            add(inputs, f"{model}: {material} pooled ({len(set(inputs['specimens']))} specimens)")
    return out, ("model", "material", "specimen")


def run_fit(task: Task, folder: Path) -> RunResult:
    """Fit one specimen or one pooled material (worker side); the fit's summary and each
    curve's measured and fitted force are written to ``folder``."""
    from tissuesim import fit
    from tissuesim.curves import read_curve
    from tissuesim.outputs import write_csv

    inp = task.inputs
    base = Path(task.cwd)
    measured = [read_curve(base / c) for c in inp["curves"]]
    curves = [
        fit.prepare(m, inp["ideal_step"], name=Path(c).name)
        for m, c in zip(measured, inp["curves"], strict=True)
    ]
    r = fit.fit(
        inp["model"],
        curves,
        inp["optimizer"],
        cost=inp["cost"],
        starts=inp["starts"],
        seed=task.seed,
    )
    owners = inp.get("specimens") or [inp["specimen"]] * len(curves)
    summary = {**r.summary(), "specimen_of_curve": owners}
    (folder / "fit.json").write_text(json.dumps(summary, indent=2) + "\n")
    for j, (c, f) in enumerate(zip(curves, r.forces, strict=True)):
        write_csv(folder / f"curve-{j}.csv", {"time_s": c.t, "measured_N": c.f, "fitted_N": f})
    by_specimen: dict[str, list[float]] = {}
    for owner, c in zip(owners, r.curves, strict=True):
        by_specimen.setdefault(owner, []).append(c.rmse_fraction_of_peak)
    outputs = {f"params.{k}": v for k, v in r.model.as_dict().items()}
    outputs.update({f"rel_std_errors.{k}": v for k, v in r.rel_std_errors.items()})
    outputs.update({f"rmse_by_specimen.{k}": statistics.fmean(v) for k, v in by_specimen.items()})
    outputs.update(
        {
            "rmse_fraction_of_peak": statistics.fmean(c.rmse_fraction_of_peak for c in r.curves),
            "bic": r.bic,
            "undetermined": r.undetermined,
            "at_bounds": r.at_bounds,
            "evaluations": r.evaluations,
            "wall_time_s": r.wall_time_s,
        }
    )
    return RunResult("ok", outputs=outputs)


def spread(values: list[float]) -> dict:
    """Mean, sample standard deviation (n - 1), coefficient of variation and range of the
    specimens' values of one parameter (standard deviation None for one specimen)."""
    mean = statistics.fmean(values)
    sd = statistics.stdev(values) if len(values) > 1 else None
    return {
        "n": len(values),
        "mean": mean,
        "sd": sd,
        "cv": sd / abs(mean) if sd is not None and mean else None,
        "min": min(values),
        "max": max(values),
    }


def _names(value) -> list[str]:
    """A list of parameter names, as a row holds it or as the table stores it (JSON text)."""
    return json.loads(value) if isinstance(value, str) else list(value or [])


def summarise(rows: list[dict]) -> dict:
    """Per model and material: the pooled fit, the spread of the specimens' own fits and
    each specimen's error under both (from the sweep table's rows)."""
    out: dict = {}
    for model in dict.fromkeys(r["in.model"] for r in rows):
        out[model] = {}
        mine = [r for r in rows if r["in.model"] == model]
        for material in dict.fromkeys(r["in.material"] for r in mine):
            here = [r for r in mine if r["in.material"] == material]
            alone = [r for r in here if r["in.fit"] == "specimen" and r["status"] == "ok"]
            pooled = next(
                (r for r in here if r["in.fit"] == "pooled" and r["status"] == "ok"), None
            )
            first = (alone or [pooled or {}])[0]  # a table row holds every model's columns
            names = [
                k[len("out.params.") :]
                for k, v in first.items()
                if k.startswith("out.params.") and v is not None
            ]
            out[model][material] = {
                "specimens": len({r["in.specimen"] for r in here if r["in.fit"] == "specimen"}),
                "failed": [r["in.specimen"] or "pooled" for r in here if r["status"] != "ok"],
                "spread": {p: spread([r[f"out.params.{p}"] for r in alone]) for p in names}
                if alone
                else {},
                "pooled": None
                if pooled is None
                else {
                    "params": {p: pooled[f"out.params.{p}"] for p in names},
                    "rmse_fraction_of_peak": pooled["out.rmse_fraction_of_peak"],
                    "undetermined": _names(pooled["out.undetermined"]),
                },
                "by_specimen": {
                    r["in.specimen"]: {
                        "params": {p: r[f"out.params.{p}"] for p in names},
                        "undetermined": _names(r["out.undetermined"]),
                        "rmse_fraction_of_peak": r["out.rmse_fraction_of_peak"],
                        "pooled_rmse_fraction_of_peak": None
                        if pooled is None
                        else pooled.get(f"out.rmse_by_specimen.{r['in.specimen']}"),
                    }
                    for r in alone
                },
            }
    return out
