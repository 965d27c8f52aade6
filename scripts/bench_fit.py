"""Benchmark identification: batched least squares versus the Nelder-Mead baseline.

Two problems, both optimisers in the same run:
- the round trip of the fit issue: the Table 4.4 nonlinear set under the
  thesis protocol (750 mm/min to 4 mm held 60 s, and 20 mm/min to 3.6 mm, both
  at 62.5 Hz) with 5 mN noise, fitted with the 8-parameter nonlinear model;
- the measured Ecoflex 00-30 ramp (tests/data, CC BY 4.0).
Nelder-Mead (the thesis's fminsearch) runs twice: with fminsearch's default
budget (200 evaluations per parameter) and until it reaches the cost least
squares found (or 50 000 evaluations). Goal (fit issue): the two-curve
8-parameter fit in <= 2 s on one core and >= 10x faster than Nelder-Mead.

Exact Jacobian (issue 15, item 5), on the Ecoflex ramp, in the same run: the
default fit with the kernel's sensitivities and with forward differences (wall
time, evaluations, cost); both run to convergence from the same start (tight
tolerances: the default budget of 200 evaluations per start stops both early on
this ill-determined problem), whose costs should agree within 1e-6; and the
exact Jacobian against central differences at the optimum. Goal: the default
exact fit in <= 2 s. Posterior (item 3): samples per second of the
8-parameter model on the Ecoflex ramp (emcee, 32 walkers, one batched
simulation per step). ``--tiny`` checks that the script runs (small settings,
numbers meaningless). Prints and saves JSON.

Issue 25, in the same script: leave one rate out on the power-law multi-rate set
(``tests/data/synthetic-multirate/power-law``, a law no fitted family contains)
for every registered model, ranked by the worst left-out curve (goal: the best
within 1.5 % of peak RMSE and 5 % largest error on every left-out rate; the regularised
spectrum, ``qlv-spectrum``, chooses its smoothness by leave-one-curve-out among the three
fitted rates, nested inside the outer loop, and reports it per fold); and the
cost of a 1 ms step of a 32 x 32 distributed tissue (the quasi-static surface,
a kinematic flat punch) with the fractional element against the nonlinear
Wiechert (goal: at most 2x). ``--part loo`` or ``--part tissue`` runs that part
alone; the other entries of the saved JSON keep their last numbers (``--part loo
--models M ...``: those models' rows alone).
"""

import argparse
import json
import os

os.environ.setdefault("NUMBA_NUM_THREADS", "1")  # one core, as the goal states

import platform  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
from scipy.optimize import minimize  # noqa: E402

from tissuesim import fit, library, protocols  # noqa: E402
from tissuesim.curves import Curve, read_curve
from tissuesim.fit import posterior  # noqa: E402
from tissuesim.fit.objective import Objective  # noqa: E402
from tissuesim.machine import describe as describe_machine  # noqa: E402
from tissuesim.outputs import write_json
from tissuesim.synthetic import sampled_curve  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
OUT = ROOT / "scripts" / "results" / "bench_fit.json"
ECOFLEX = ROOT / "tests" / "data" / "ecoflex-compression-ramp" / "EF30_0T_A1.csv"
POWER_LAW = ROOT / "tests" / "data" / "synthetic-multirate" / "power-law"
RAMPS_S = (0.1, 1.0, 10.0, 100.0)  # the power-law set's ramp durations


def power_law_curves(every: int) -> list[fit.FitCurve]:
    """The power-law set: every sample of the ramp and of the first 2 s of the hold (the
    fast relaxation), every ``every``-th after."""
    out = []
    for ramp in RAMPS_S:
        c = read_curve(POWER_LAW / f"ramp-hold-{ramp:g}s.csv")
        end, _ = fit.loading_end(c.x, c.t)
        keep = c.t <= c.t[end] + 2.0
        keep[::every] = keep[-1] = True
        thin = Curve(c.t[keep], c.x[keep], c.f[keep], f"ramp {ramp:g} s")
        out.append(fit.prepare(thin, name=thin.source))
    return out


def _loo_models() -> dict:
    """Every registered model."""
    return {name: fit.model_class(name) for name in fit.FIT_ORDER}


def leave_one_rate_out(
    tiny: bool, only: list[str] | None = None, saved: dict | None = None
) -> dict:
    """Every model fitted to three rates, predicting the fourth; ranked by the worst.
    ``only``: these models alone, their rows replacing those of ``saved`` (the others
    kept)."""
    from tissuesim.fit.validation import leave_one_out

    curves = power_law_curves(every=50 if tiny else 10)
    models = _loo_models()
    names = only or (("kelvin", "nonlinear-fractional-wiechert") if tiny else list(models))
    rows = [r for r in (saved or {}).get("models", []) if r["model"] not in names]
    for name in names:
        cls = models[name]
        t0 = time.perf_counter()
        v = leave_one_out(cls, curves, starts=1 if tiny else 2)
        rows.append(
            {
                "model": name,
                "parameters": _fitted_count(cls, curves, v),
                "rmse_fraction_of_peak": [c.rmse_fraction_of_peak for c in v.left_out],
                "max_error_fraction_of_peak": [c.max_error_fraction_of_peak for c in v.left_out],
                "worst_rmse_fraction_of_peak": v.worst_error,
                "wall_time_s": time.perf_counter() - t0,
            }
        )
        if v.left_out[0].regularisation is not None:  # qlv-spectrum: its penalty per fold
            rows[-1]["regularisation"] = {
                key: [c.regularisation[key] for c in v.left_out]
                for key in ("lambda", "effective_parameters", "active_weights")
            }
        print(f"loo {name}: worst {100 * v.worst_error:.2f} % ({rows[-1]['wall_time_s']:.0f} s)")
    rows.sort(key=lambda r: r["worst_rmse_fraction_of_peak"])
    return {
        "curves": [c.name for c in curves],
        "samples": [c.samples for c in curves],
        "models": rows,
    }


def _fitted_count(cls, curves, v) -> int:
    """Fitted values: the space's log-parameters; for a regularised spectrum the elastic
    law's and the weights of the first fold's grid, its fixed times not counted (the
    effective number is in ``regularisation``)."""
    if v.left_out[0].regularisation is None:
        return len(fit.make_space(cls, curves).names)
    return sum(1 for n in v.left_out[0].params if not n.startswith("tau"))


def tissue_step(tiny: bool) -> dict:
    """Wall time of a 32 x 32 palpation (kinematic flat punch, 3 mm held) per 1 ms step
    (median of 5 runs, the two models alternated), nonlinear Wiechert (Table 4.6) against
    the fractional element of equal springs, and the regularised spectrum's element
    (``nonlinear-wiechert-spectrum``: its 16 branches of 1 ms-100 s with the same spring-pot's
    weights, the trapezoidal rule on its grid); the ratios are the medians over the pairs."""
    import math

    from tissuesim.indenters import Indenter
    from tissuesim.palpation import Palpation, palpate
    from tissuesim.rheology import NonlinearFractionalWiechert, SpectrumWiechert
    from tissuesim.rheology.qlv_spectrum import spectrum_times
    from tissuesim.scene import SceneSpec
    from tissuesim.tissue.grid import GridSpec

    nw = library.get("beef-liver-nonlinear-specific").specific_params()
    frac = NonlinearFractionalWiechert(
        k0=nw.k0, kappa0=nw.kappa0, c=nw.k1, alpha=0.3, kappa=nw.kappa1
    )
    history = protocols.ramp_hold(3e-3, 100e-3 / 60, 0.5 if tiny else 5.0, 1e-3)
    scene = SceneSpec(arm="mocap", indenter=Indenter("flat", 30e-3), grid=GridSpec(32, 32))
    tau = spectrum_times(100.0)
    step = math.log(tau[1] / tau[0])
    weights = nw.k1 * math.sin(0.3 * math.pi) / math.pi * step * tau**-0.3
    spectrum = SpectrumWiechert(
        k0=nw.k0, kappa0=nw.kappa0, kappa=nw.kappa1, k=tuple(weights), tau=tuple(tau)
    )
    models = {
        "nonlinear-wiechert": nw,
        "nonlinear-fractional-wiechert": frac,
        "nonlinear-wiechert-spectrum": spectrum,
    }
    for params in models.values():  # compile
        palpate(Palpation(scene, params, protocols.ramp_hold(1e-3, 1e-2, 0.01, 1e-3)))
    runs = {label: [] for label in models}
    for _ in range(1 if tiny else 5):  # alternated: a shared machine's load drifts
        for label, params in models.items():
            t0 = time.perf_counter()
            palpate(Palpation(scene, params, history))
            runs[label].append(1e6 * (time.perf_counter() - t0) / history.t.size)
    out = {
        label: {
            "us_per_step": float(np.median(us)),
            "branches": models[label].network().nb,
            "us_per_step_runs": us,
        }
        for label, us in runs.items()
    }
    pairs = np.divide(*(runs[k] for k in ("nonlinear-fractional-wiechert", "nonlinear-wiechert")))
    out["ratio"] = float(np.median(pairs))  # the median of the alternated pairs' ratios
    out["ratio_runs"] = pairs.tolist()
    pairs = np.divide(*(runs[k] for k in ("nonlinear-wiechert-spectrum", "nonlinear-wiechert")))
    out["ratio_spectrum"] = float(np.median(pairs))
    out["ratio_spectrum_runs"] = pairs.tolist()
    return out


def problems() -> dict[str, list[fit.FitCurve]]:
    truth = library.get("beef-liver-nonlinear").model_params()
    rng = np.random.default_rng(7)
    relax = protocols.ramp_hold(4e-3, 750e-3 / 60, 60.0, 1e-3)
    slow = protocols.ramp(3.6e-3, 20e-3 / 60, 1e-3)
    return {
        "round-trip (Table 4.4 nonlinear, 2 curves)": [
            fit.prepare(sampled_curve(truth, relax, 62.5, 5e-3, rng, "relax")),
            fit.prepare(sampled_curve(truth, slow, 62.5, 5e-3, rng, "slow")),
        ],
        "Ecoflex 00-30 ramp (measured)": [fit.prepare(read_curve(ECOFLEX))],
    }


def nm_to_target(curves, target: float, max_evals: int) -> dict:
    """Nelder-Mead on the thesis cost until it is within 0.1 % of ``target`` [N]."""
    space = fit.make_space(fit.model_class("nonlinear-wiechert"), curves)
    obj = fit.Objective(space, curves)
    best = [np.inf]

    def f(th):
        c = float(obj.rmse_sum(space.clip(th))[0])
        best[0] = min(best[0], c)
        if best[0] <= 1.001 * target:
            raise StopIteration
        return c

    t0 = time.perf_counter()
    try:
        minimize(
            f,
            space.start,
            method="Nelder-Mead",
            options={
                "maxfev": max_evals,
                "maxiter": max_evals,
                "xatol": 0,
                "fatol": 0,
                "adaptive": True,
            },
        )
    except StopIteration:
        pass
    return {
        "wall_time_s": time.perf_counter() - t0,
        "evaluations": obj.evaluations,
        "rmse_sum_N": best[0],
        "reached": bool(best[0] <= 1.001 * target),
    }


def exact_jacobian(curves, tiny: bool) -> dict:
    """Exact against finite-difference Jacobian on the Ecoflex ramp (issue 15, item 5)."""
    out = {}
    kw = {"starts": 1} if tiny else {}
    for jac in ("exact", "fd"):
        r = fit.fit("nonlinear-wiechert", curves, jacobian=jac, **kw)
        out[f"default_{jac}"] = {
            "wall_time_s": r.wall_time_s,
            "evaluations": r.evaluations,
            "wls": r.wls,
            "undetermined": r.undetermined,
        }
    budget = 30 if tiny else 5000
    for jac in ("exact", "fd"):
        r = fit.fit(
            "nonlinear-wiechert",
            curves,
            jacobian=jac,
            starts=1,
            max_evaluations=budget,
            tolerance=1e-10,
        )
        out[f"converged_{jac}"] = {
            "wall_time_s": r.wall_time_s,
            "evaluations": r.evaluations,
            "wls": r.wls,
        }
    out["converged_cost_rel_difference"] = abs(
        out["converged_exact"]["wls"] / out["converged_fd"]["wls"] - 1
    )
    # the Jacobian itself, at the default optimum, against central differences (step 1e-4)
    space = fit.make_space(fit.model_class("nonlinear-wiechert"), curves)
    obj = Objective(space, curves)
    theta = np.log(list(fit.fit("nonlinear-wiechert", curves, starts=1).model.as_dict().values()))
    _, jac = obj.residuals_and_jacobian(theta)
    e = np.eye(theta.size) * 1e-4
    r = obj.residuals(np.vstack([theta + e, theta - e]))
    fd = ((r[: theta.size] - r[theta.size :]) / 2e-4).T
    col = np.max(np.abs(jac - fd), axis=0) / np.max(np.abs(fd), axis=0)
    out["jacobian_max_column_rel_error_vs_central_fd"] = dict(
        zip(space.names, col.tolist(), strict=True)
    )
    out["speedup_default_fit"] = (
        out["default_fd"]["wall_time_s"] / out["default_exact"]["wall_time_s"]
    )
    return out


def posterior_rate(curves, tiny: bool) -> dict:
    """Posterior samples per second, 8-parameter model on the Ecoflex ramp."""
    r = fit.fit("nonlinear-wiechert", curves, starts=1 if tiny else 4)
    obj = Objective(fit.make_space(fit.model_class("nonlinear-wiechert"), curves), curves)
    steps = 30 if tiny else 1000
    p = posterior.sample(
        obj,
        r.theta,
        walkers=32,
        steps=steps,
        seed=0,
        spread=posterior.start_spread(r.rel_std_errors),
    )
    return {
        "walkers": p.walkers,
        "steps": steps,
        "wall_time_s": p.wall_time_s,
        "samples_per_s": p.evaluations / p.wall_time_s,
        "converged": p.converged,
        "max_autocorrelation_time": float(np.max(p.tau)),
        "undetermined_posterior": p.undetermined,
        "undetermined_gauss_newton": r.undetermined,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--out", type=Path, default=OUT)
    parser.add_argument("--max-nm-evals", type=int, default=50_000)
    parser.add_argument("--tiny", action="store_true", help="check the script runs (seconds)")
    parser.add_argument("--part", choices=("all", "loo", "tissue"), default="all")
    parser.add_argument(
        "--models",
        nargs="+",
        help="with --part loo: these models only (their rows replace the saved ones)",
    )
    args = parser.parse_args()
    if args.part != "all":
        saved = json.loads(args.out.read_text()) if args.out.exists() else {}
        if args.part == "loo":
            part = leave_one_rate_out(args.tiny, args.models, saved.get("leave_one_rate_out"))
        else:
            part = tissue_step(args.tiny)
        key = "leave_one_rate_out" if args.part == "loo" else "tissue_step_32x32"
        saved.update({key: part, "machine": describe_machine()})
        saved.setdefault("goals", {}).update(_issue25_goals(saved))
        write_json(args.out, saved)
        print(json.dumps(part, indent=1))
        return
    ecoflex = problems()["Ecoflex 00-30 ramp (measured)"]
    fit.fit("kelvin", ecoflex)  # compile the kernel first
    if args.tiny:
        args.max_nm_evals = 50
    jacobian = exact_jacobian(ecoflex, args.tiny)
    print("exact Jacobian:", json.dumps(jacobian, indent=1))
    post = posterior_rate(ecoflex, args.tiny)
    print("posterior:", json.dumps(post, indent=1))

    rows = []
    for name, curves in problems().items():
        if args.tiny:
            break
        lsq = fit.fit("nonlinear-wiechert", curves, optimizer="lsq")
        nm = fit.fit("nonlinear-wiechert", curves, optimizer="nm")
        target = nm_to_target(curves, lsq.rmse_sum_N, args.max_nm_evals)
        row = {"problem": name, "samples": sum(c.samples for c in curves)}
        for label, r in (("lsq", lsq), ("nm_fminsearch_budget", nm)):
            row[label] = {
                "wall_time_s": r.wall_time_s,
                "evaluations": r.evaluations,
                "rmse_sum_N": r.rmse_sum_N,
                "wls": r.wls,
                "rmse_fraction_of_peak": [c.rmse_fraction_of_peak for c in r.curves],
            }
        row["nm_to_lsq_cost"] = target
        row["speedup_vs_nm_budget"] = nm.wall_time_s / lsq.wall_time_s
        row["speedup_vs_nm_to_equal_cost"] = (
            target["wall_time_s"] / lsq.wall_time_s if target["reached"] else None
        )
        rows.append(row)
        print(
            f"{name}: lsq {lsq.wall_time_s:.2f} s ({lsq.evaluations} sets, "
            f"cost {lsq.rmse_sum_N:.4g} N); nm {nm.wall_time_s:.2f} s "
            f"(cost {nm.rmse_sum_N:.4g} N); nm to lsq's cost: {target['wall_time_s']:.2f} s, "
            f"{target['evaluations']} sets, reached={target['reached']}"
        )
    two_curve = (
        rows[0]
        if rows
        else {
            "lsq": {"wall_time_s": None},
            "speedup_vs_nm_budget": None,
            "speedup_vs_nm_to_equal_cost": None,
        }
    )
    result = {
        "benchmark": "bench_fit",
        "machine": describe_machine(),
        "python": platform.python_version(),
        "threads": os.environ["NUMBA_NUM_THREADS"],
        "problems": rows,
        "exact_jacobian_ecoflex": jacobian,
        "posterior_ecoflex": post,
        "goals": {
            "ecoflex_exact_fit_s": {
                "goal": 2.0,
                "measured": jacobian["default_exact"]["wall_time_s"],
            },
            "converged_cost_rel_difference": {
                "goal": 1e-6,
                "measured": jacobian["converged_cost_rel_difference"],
            },
            "two_curve_fit_s": {"goal": 2.0, "measured": two_curve["lsq"]["wall_time_s"]},
            "speedup_vs_nelder_mead": {
                "goal": 10.0,
                "vs_fminsearch_budget": two_curve["speedup_vs_nm_budget"],
                "vs_equal_cost": two_curve["speedup_vs_nm_to_equal_cost"],
            },
        },
    }
    result["leave_one_rate_out"] = leave_one_rate_out(args.tiny)
    result["tissue_step_32x32"] = tissue_step(args.tiny)
    result["goals"].update(_issue25_goals(result))
    write_json(args.out, result)
    print(json.dumps(result["goals"], indent=2))


def _issue25_goals(result: dict) -> dict:
    out = {}
    loo = result.get("leave_one_rate_out")
    if loo:
        best = loo["models"][0]
        out["leave_one_rate_out_best"] = {
            "model": best["model"],
            "goal_rmse": 0.015,
            "measured_worst_rmse": best["worst_rmse_fraction_of_peak"],
            "goal_max": 0.05,
            "measured_worst_max": max(best["max_error_fraction_of_peak"]),
        }
    step = result.get("tissue_step_32x32")
    if step:
        out["fractional_tissue_step_ratio"] = {"goal": 2.0, "measured": step["ratio"]}
    return out


if __name__ == "__main__":
    main()
