"""``tissuesim fit``: identify model parameters from measured force curves."""

import datetime
import sys
from pathlib import Path

import numpy as np

from tissuesim import library, rerun_log
from tissuesim.cli import output_options
from tissuesim.curves import describe_curve, read_curve
from tissuesim.errors import OptionError, OutputError, ParameterError
from tissuesim.library import REFERENCE_AREA_M2
from tissuesim.outputs import check_output, dumps_json, is_stream
from tissuesim.rheology import MODELS, model_class
from tissuesim.units import parameter_unit, parse_quantity

WEIGHTINGS = ("peak", "relative", "log")  # tissuesim.fit.WEIGHTINGS (not imported: scipy)
PRIORS = ("log-uniform", "uniform")  # tissuesim.fit.posterior.PRIORS


def add_parser(sub) -> None:
    p = sub.add_parser(
        "fit",
        help="fit tissue-model parameters to measured force curves",
        description="Fit a model (or every model) to one or more measured curves at once, each "
        "simulated under its own measured depth history. Curves: SI CSV time_s,depth_m,force_N "
        "or a testing-machine export (Time (s), Compression (mm), Load (N)).",
    )
    p.add_argument(
        "--model",
        default="nonlinear-wiechert",
        help="model name, or 'all' to rank every model by BIC (default nonlinear-wiechert)",
    )
    p.add_argument(
        "--curve",
        action="append",
        required=True,
        metavar="FILE",
        help="measured curve (repeat for several; required)",
    )
    p.add_argument(
        "--area",
        help="specimen face area, e.g. 400mm2: adds specific parameters, and the saved entry's "
        "plausibility check uses it (default: unknown)",
    )
    p.add_argument(
        "--ideal-step",
        action="store_true",
        help="fit a loading followed by a hold as an ideal step (the thesis's bias; default off)",
    )
    p.add_argument(
        "--optimizer",
        default="lsq",
        choices=["lsq", "nm"],
        help="least squares (multi-start) or Nelder-Mead (default lsq)",
    )
    p.add_argument(
        "--cost",
        choices=["wls", "rmse"],
        help="wls (default for lsq) or the thesis's sum of RMSE (default for nm)",
    )
    p.add_argument(
        "--weighting",
        default="peak",
        choices=list(WEIGHTINGS),
        help="residuals as a fraction of each curve's peak, relative to each sample's force, "
        "or as differences of log forces (small strains count; default peak)",
    )
    p.add_argument(
        "--height",
        help="specimen height, e.g. 30mm: reports the model's small-strain "
        "(0.5-5 %%) modulus error against the data's (default: unknown, not reported)",
    )
    p.add_argument(
        "--branches",
        type=int,
        help="relaxation branches of generalized-maxwell, nonlinear-wiechert-n, qlv "
        "(default: the model's own, 3)",
    )
    p.add_argument(
        "--jacobian",
        default="exact",
        choices=["exact", "fd"],
        help="least squares' Jacobian: the kernel's exact sensitivities or forward "
        "differences (default exact)",
    )
    p.add_argument("--starts", type=int, default=4, help="least-squares starts, >= 1 (default 4)")
    p.add_argument("--seed", type=int, default=0, help="seed of the random screening (default 0)")
    p.add_argument(
        "--save-tissue",
        metavar="NAME",
        help="add the (best) fit to the user tissue library under NAME, with the range the "
        "curves cover (default: not saved)",
    )
    post = p.add_argument_group("posterior (ensemble MCMC, docs/fitting.md)")
    post.add_argument(
        "--posterior",
        action="store_true",
        help="sample the (best) fit's posterior: credible intervals, noise level, "
        "convergence (default off)",
    )
    post.add_argument(
        "--prior",
        choices=list(PRIORS),
        help="log-uniform (flat in ln p) or uniform (flat in p), within the fit's "
        "bounds (default log-uniform)",
    )
    post.add_argument("--walkers", type=int, help="ensemble walkers (default 4 x parameters)")
    post.add_argument("--steps", type=int, help="steps of every walker (default 2000)")
    post.add_argument("--corner", metavar="FILE.png", help="corner plot (default: none)")
    p.add_argument(
        "--validate",
        choices=["loo"],
        help="leave-one-curve-out: fit all but one curve, predict it, for each; ranks the "
        "models by predictive error (needs >= 2 curves; default off)",
    )
    output_options.add_output_args(p, "fit", json_what="the results")
    p.set_defaults(run=run)


def run(args) -> int:
    from tissuesim import fit  # scipy.optimize: imported when used

    area = parse_quantity(args.area, "area", "--area") if args.area else None
    if area is not None and not area > 0:
        raise ParameterError("area", f"must be > 0, got {args.area}")
    if args.starts < 1:
        raise ParameterError("starts", f"must be >= 1, got {args.starts}")
    height = parse_quantity(args.height, "length", "--height") if args.height else None
    if height is not None and not height > 0:
        raise ParameterError("height", f"must be > 0, got {args.height}")
    _check_posterior_options(args)
    if args.validate and len(args.curve) < 2:
        raise OptionError("--validate loo needs at least two --curve files")
    models = list(MODELS) if args.model == "all" else [args.model]
    if args.model != "all":
        cls = model_class(args.model)  # an unknown model fails before any work
        if args.branches is not None and cls.default_branches is None:
            raise OptionError(
                f"--branches has no effect with --model {args.model} (a fixed number of branches)"
            )
        if args.save_tissue is not None and not cls.uses_network:
            raise OptionError(
                f"--save-tissue: {args.model} does not map onto the tissue "
                "network; it cannot be simulated as a library tissue"
            )
        if args.posterior:
            _check_sampled(cls)
    if args.branches is not None and args.branches < 1:
        raise ParameterError("branches", f"must be >= 1, got {args.branches}")
    if args.save_tissue is not None:
        library.user_entry_path(args.save_tissue)
    outs = output_options.outputs(args, inputs=tuple(args.curve))
    corner = _corner_output(args, outs)
    measured = [read_curve(path) for path in args.curve]
    curves = [
        fit.prepare(c, args.ideal_step, name=Path(c.source).name, height=height) for c in measured
    ]
    kw = {
        "cost": args.cost,
        "starts": args.starts,
        "seed": args.seed,
        "weighting": args.weighting,
        "jacobian": args.jacobian,
    }

    def fit_kw(name: str) -> dict:
        # --branches applies to the models whose number of branches is free
        free = model_class(name).default_branches is not None
        return {**kw, "branches": args.branches if free else None}

    with outs.session() as tx:
        results = sorted(
            (
                fit.fit(name, curves, args.optimizer, **fit_kw(name))
                for name in (fit.FIT_ORDER if args.model == "all" else models)
            ),
            key=lambda r: r.bic,
        )
        best = results[0]
        validation = None
        if args.validate:
            from tissuesim.fit.validation import leave_one_out, rank

            validation = rank(
                [
                    leave_one_out(
                        r.model.name, curves, optimizer=args.optimizer, **fit_kw(r.model.name)
                    )
                    for r in results
                ]
            )
        if args.posterior:
            best.posterior = _posterior(fit, args, best, curves, corner, tx)
        meta = {
            "curves": [c.name for c in curves],
            "ideal_step": args.ideal_step,
            "best": best.model.name,
            "params (SI)": best.model.as_dict(),
        }
        with rerun_log.Recorder(outs.rerun, "fit", meta, tx) as log:
            for j, c in enumerate(curves):
                series = {f"fit/{c.name}/measured": c.f}
                for r in results[:3]:
                    series[f"fit/{c.name}/{r.model.name}"] = r.forces[j]
                    series[f"residuals/{c.name}/{r.model.name}"] = r.forces[j] - c.f
                log.scalars(c.t, series)
        if outs.plot is not None:
            from tissuesim.plotting import plot_fit

            plot_fit(tx.reserve(outs.plot), curves, {r.model.name: r.forces for r in results[:3]})
    saved = None
    if args.save_tissue is not None and not best.model.uses_network:
        raise OptionError(
            f"--save-tissue: the best fit, {best.model.name}, does not map onto "
            "the tissue network; give --model to save another one"
        )
    if args.save_tissue is not None:  # last: the library entry is its own atomic file
        path, status = library.save_user_entry(_entry(args, best, measured, area))
        saved = {
            "name": args.save_tissue,
            "file": str(path),
            "usable": status.usable,
            "status": status.reason,
        }
        if not status.usable:
            hint = "" if area is not None else "; give --area so that it scales with your specimen"
            print(
                f"tissuesim fit: warning: saved {args.save_tissue!r} marked unusable (simulate "
                f"and palpate need --force): {status.reason}{hint}",
                file=sys.stderr,
            )

    report = {
        "curves": [describe_curve(c) for c in measured],
        "ideal_step": args.ideal_step,
        "results": [_summary(r, area) for r in results],
        "best": best.model.name,
        "validation": None if validation is None else [v.summary() for v in validation],
        "saved_tissue": saved,
        "corner": None if corner is None else str(corner),
        "plot": None if outs.plot is None else str(outs.plot),
        "rerun": str(outs.rerun.path) if outs.rerun.path else outs.rerun.mode,
    }
    for line in best.hints.values():  # the best fit's undetermined parameters: what would pin them
        output_options.warn(f"tissuesim fit: warning: {line}")
    if args.json:
        print(dumps_json(report))
    else:
        for r in results:
            rmse = ", ".join(
                f"{c.rmse_N:.4g} N ({100 * c.rmse_fraction_of_peak:.2f} %)" for c in r.curves
            )
            flag = f"; undetermined: {', '.join(r.undetermined)}" if r.undetermined else ""
            if r.regularisation is not None:  # a regularised spectrum: its penalty
                reg = r.regularisation
                flag += (
                    f"; smoothness {reg['lambda']:.3g} by {reg['lambda_chosen_by']}, "
                    f"{reg['effective_parameters']:.1f} effective parameters"
                )
            modulus = [
                c.small_strain_modulus_error
                for c in r.curves
                if c.small_strain_modulus_error is not None
            ]
            mod = (
                "; small-strain modulus " + ", ".join(f"{100 * e:+.1f} %" for e in modulus)
                if modulus
                else ""
            )
            print(
                f"{r.model.name}: RMSE {rmse}{mod}; BIC {r.bic:.1f}; "
                f"{r.evaluations} evaluations in {r.wall_time_s:.2f} s{flag}"
            )
            for line in _param_lines(r, area):
                print(line)
        if args.model == "all":
            print(f"best by BIC: {best.model.name}")
        if validation is not None:
            for v in validation:
                each = ", ".join(f"{100 * c.rmse_fraction_of_peak:.2f} %" for c in v.left_out)
                largest = max(c.max_error_fraction_of_peak for c in v.left_out)
                print(
                    f"leave-one-out {v.model}: predicted {each} of peak (worst "
                    f"{100 * v.worst_error:.2f} %, mean {100 * v.predictive_error:.2f} %; "
                    f"largest error {100 * largest:.1f} %)"
                )
            print(f"best by predictive error (worst left-out curve): {validation[0].model}")
        if best.posterior is not None:
            ps = best.posterior
            state = "converged" if ps["converged"] else "NOT converged (run longer: --steps)"
            rate = "" if ps["samples_per_s"] is None else f", {ps['samples_per_s']:.0f} samples/s"
            print(
                f"posterior of {best.model.name} ({ps['prior']} prior, {state}{rate}): "
                "median and central 95 % credible interval"
                + (f"; undetermined: {', '.join(ps['undetermined'])}" if ps["undetermined"] else "")
            )
            for line in _posterior_lines(ps, area, set(best.model.area_scaled_fields())):
                print(line)
        if saved:
            state = "usable" if saved["usable"] else "marked UNUSABLE"
            print(f"saved tissue {args.save_tissue!r} ({state}) -> {saved['file']}")
    return 0


def _check_posterior_options(args) -> None:
    given = [n for n in ("prior", "walkers", "steps", "corner") if getattr(args, n) is not None]
    if given and not args.posterior:
        raise OptionError(f"--{given[0]} is read only with --posterior")
    if args.walkers is not None and args.walkers < 2:
        raise ParameterError("walkers", f"must be >= 2, got {args.walkers}")
    if args.steps is not None and args.steps < 20:
        raise ParameterError("steps", f"must be >= 20, got {args.steps}")
    if args.corner == "":
        raise OutputError("--corner: the file name must not be empty")


def _corner_output(args, outs) -> Path | None:
    """The checked corner-plot target (before any work), or None."""
    if args.corner is None:
        return None
    path = check_output(Path(args.corner), output_options.PLOT_SUFFIXES)
    if is_stream(path):
        return path
    for option, other in (("--plot", outs.plot), ("--rerun", outs.rerun.path)):
        if other is not None and path.resolve() == Path(other).resolve():
            raise OutputError(f"--corner and {option} both name {path}")
    for source in args.curve:
        if Path(source).exists() and path.resolve() == Path(source).resolve():
            raise OutputError(f"--corner {path} is also an input: it would be overwritten")
    return path


def _check_sampled(cls) -> None:
    """The posterior samples a model's log-parameters: a regularised spectrum has none."""
    if getattr(cls, "regularised", False):
        raise OptionError(
            f"--posterior: {cls.name}'s weights come from penalised non-negative least "
            "squares (zero on part of the spectrum), not from log-parameters the sampler "
            "could walk; give --model with another model"
        )


def _posterior(fit, args, best, curves, corner, tx) -> dict:
    """Sample the best fit's posterior (its weighting), draw the corner plot; the summary."""
    from tissuesim.fit import posterior
    from tissuesim.fit.objective import Objective

    _check_sampled(type(best.model))
    space = fit.make_space(type(best.model), curves, best.branches)
    obj = Objective(space, curves, args.weighting)
    post = posterior.sample(
        obj,
        best.theta,
        prior=args.prior or "log-uniform",
        walkers=args.walkers,
        steps=args.steps or 2000,
        seed=args.seed,
        spread=posterior.start_spread(best.rel_std_errors),
    )
    if corner is not None:
        from tissuesim.plotting import plot_corner

        thin = max(1, post.samples.shape[0] // 5000)
        plot_corner(
            tx.reserve(corner),
            post.values[::thin],
            list(post.names),
            marks=np.exp(best.theta),
            title=f"{best.model.name} posterior",
        )
    return post.summary()


def _summary(r, area: float | None) -> dict:
    """A result for the JSON report: strict JSON (:func:`tissuesim.outputs.dumps_json` makes a
    non-finite value null), and the reason beside every value that goes missing."""
    out = r.summary()
    out["param_units"] = {n: parameter_unit(n) for n in out["params"]}
    out["std_errors_missing"] = _missing(
        r.std_errors,
        "not determined by the data: its direction of parameter space is flat "
        "(Gauss-Newton), the standard error is infinite",
    )
    for c in out["curves"]:
        e = c.get("small_strain_modulus_error")
        if e is not None and not np.isfinite(e):
            c["small_strain_modulus_error_missing"] = (
                "the data's small-strain slope is zero: no relative error"
            )
    if r.posterior is not None:
        ps = out["posterior"] = dict(r.posterior)
        ps["autocorrelation_time_missing"] = _missing(
            ps["autocorrelation_time_steps"],
            "the chain is too short to estimate it (run longer: --steps)",
        )
        ps["effective_sample_size_missing"] = _missing(
            ps["effective_sample_size"], "no autocorrelation time to divide by"
        )
    if area is not None:
        out["specimen_area_m2"] = area
        out["specific_params"] = r.model.scaled(1.0 / area).as_dict()
        out["specific_param_units"] = {
            n: parameter_unit(n, per_area=n in r.model.area_scaled_fields())
            for n in out["specific_params"]
        }
        out["reference_params_400mm2"] = r.model.scaled(REFERENCE_AREA_M2 / area).as_dict()
    return out


def _missing(values: dict[str, float], reason: str) -> dict[str, str]:
    """The reason for each value that is not finite (written as null)."""
    return {n: reason for n, v in values.items() if v is None or not np.isfinite(v)}


def _param_lines(r, area: float | None) -> list[str]:
    """Each parameter: estimate with unit, standard error (absolute and relative), and the
    specific value (per m^2 of ``area``) when the area is known; a table."""
    params = r.model.as_dict()
    specific = r.model.scaled(1.0 / area).as_dict() if area is not None else None
    scaled = set(r.model.area_scaled_fields())
    rows = [["parameter", "estimate", "standard error (Gauss-Newton)"]]
    if specific is not None:
        rows[0].append(f"specific (per m^2 of the {area * 1e6:.5g} mm2 face)")
    for n, v in params.items():
        unit = parameter_unit(n)
        se, rel = r.std_errors.get(n), r.rel_std_errors.get(n)
        if se is None and getattr(r.model, "regularised", False) and n.startswith("tau"):
            err = "not fitted (the grid's rule)"
        elif se is None and getattr(r.model, "regularised", False):
            err = "regularised (smoothness penalty): none"
        elif se is None:
            err = "not fitted"
        elif not np.isfinite(se):
            err = "not determined (flat direction)"
        else:
            err = f"+/- {_q(se, unit, '.3g')} ({100 * rel:.3g} %)"
            if n in r.undetermined:
                err += ", undetermined"
        row = [n, _q(v, unit, ".6g"), err]
        if specific is not None:
            row.append(_q(specific[n], parameter_unit(n, per_area=n in scaled), ".6g"))
        rows.append(row)
    return _table(rows)


def _q(value: float, unit: str, fmt: str) -> str:
    """A value with its unit (none for a fraction)."""
    return f"{value:{fmt}} {unit}" if unit else f"{value:{fmt}}"


def _interval(lo: float, hi: float, unit: str) -> str:
    return f"[{lo:.4g}, {hi:.4g}]" + (f" {unit}" if unit else "")


def _table(rows: list[list[str]]) -> list[str]:
    """Rows as lines, indented, each column as wide as its widest cell."""
    widths = [max(len(row[j]) for row in rows) for j in range(len(rows[0]))]
    return [
        "  " + "   ".join(c.ljust(w) for c, w in zip(row, widths, strict=True)).rstrip()
        for row in rows
    ]


def _posterior_lines(ps: dict, area: float | None, scaled: set[str]) -> list[str]:
    """Each parameter's posterior median and central 95 % interval with its unit (lumped,
    and specific per m^2 of ``area`` when known); a table."""
    rows = [["parameter", "median", "95 % credible interval"]]
    if area is not None:
        rows[0] += ["specific median", "specific 95 % interval"]
    for n, med in ps["median"].items():
        unit = parameter_unit(n)
        lo, hi = ps["credible_95"][n]
        flag = ", undetermined" if n in ps["undetermined"] else ""
        row = [n, _q(med, unit, ".4g"), _interval(lo, hi, unit) + flag]
        if area is not None:
            f = 1.0 / area if n in scaled else 1.0
            u = parameter_unit(n, per_area=n in scaled)
            row += [_q(med * f, u, ".4g"), _interval(lo * f, hi * f, u)]
        rows.append(row)
    return _table(rows)


def _entry(args, r, measured, area) -> dict:
    """The library entry of a fit: parameters, a summary protocol per curve (for the
    plausibility check) and the range the curves cover (for the validity check)."""
    from tissuesim import fit  # scipy.optimize: imported when used

    protocols = []
    for c in measured:
        i, held = fit.loading_end(c.x, c.t - c.t[0])
        depth, t_load = float(c.x[i]), float(c.t[i] - c.t[0])
        p = {
            "protocol": "ramp-hold" if held else "ramp",
            "depth_m": depth,
            "rate_m_s": depth / t_load if t_load > 0 else depth / 1e-3,
            "note": f"summary of {Path(c.source).name} (mean loading rate)",
        }
        if held:
            p["hold_s"] = float(c.t[-1] - c.t[i])
        protocols.append(p)
    files = [str(Path(c.source).resolve()) for c in measured]
    names = ", ".join(Path(f).name for f in files)
    rates = [p["rate_m_s"] for p in protocols]
    validity = library.Validity(
        depth_m=max(float(c.x.max()) for c in measured),
        rate_m_s=(min(rates), max(rates)),
        hold_s=max(p.get("hold_s", 0.0) for p in protocols),
        ideal_step=args.ideal_step,
        source=f"the fitted curves ({names}): deepest depth, mean loading rates, longest hold",
    )
    return {
        "name": args.save_tissue,
        "model": r.model.name,
        "kind": "lumped",
        "params": r.model.as_dict(),
        "area_m2": area,
        "specimen_area_m2": area,
        "specimen": "fitted by tissuesim fit to " + names,
        "protocols": protocols,
        "validity": validity.as_dict(),
        "source": f"tissuesim fit ({r.optimizer}, {r.cost}), {datetime.date.today().isoformat()}",
        **_intervals(r),
        "ambiguities": [f"parameter not determined by the data: {n}" for n in r.undetermined]
        + ([] if area is not None else ["specimen area not given: lumped values of the specimen"]),
        "provenance": {
            "files": files,
            "date": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
            "model": r.model.name,
            "optimizer": r.optimizer,
            "ideal_step": args.ideal_step,
            "rmse_N": [c.rmse_N for c in r.curves],
        },
    }


def _intervals(r) -> dict:
    """The posterior's credible intervals for the library entry (none without --posterior)."""
    if r.posterior is None:
        return {}
    ps = r.posterior
    return {
        "credible_intervals": {
            "intervals_95": ps["credible_95"],
            "median": ps["median"],
            "prior": ps["prior"],
            "converged": ps["converged"],
            "undetermined": ps["undetermined"],
            "effective_sample_size": ps["effective_sample_size"],
            "noise": ps["noise"],
            "note": "lumped values of the fitted specimen (SI), like params",
        }
    }
