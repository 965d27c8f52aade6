"""Reproduce the thesis's Leong-liver identification (Table 4.1, section 4.1.2).

1. From the published curve fit ``F = A e^{-X t} + B e^{-Y t} + C`` (Eq. 4.2,
   Table 4.1) recover k0, k1, k2, b1, b2 by Eqs. 4.3-4.7 with y0 = 7 mm, and
   compare with the published parameters; X is inconsistent (docs/thesis.md, A1).
2. Section 4.1.2: drive the same parameters by the real ramp (1 mm/s to 7 mm;
   the thesis also says 10 mm/s once, so both are run) instead of an ideal
   step, and refit one Maxwell branch (k1* = a k1, b1* = c b1) so the ramp-driven
   model matches again. The thesis reports RMSE 0.0329 N (ideal step against
   the data), 0.5022 N (ramp-driven against the data) and 0.0322 N after the
   refit with a = 2, c = 1.9.

Leong et al.'s measured curve is not available here. The ideal-step curve of
the published parameters stands in for it: it matched the data to 0.0329 N,
so RMSEs against it are comparable to the thesis's within about that much.
Prints and saves JSON.
"""

import argparse
import json
from pathlib import Path

import numpy as np
from scipy.optimize import least_squares

from tissuesim import library, protocols
from tissuesim.outputs import write_json
from tissuesim.rheology import Wiechert
from tissuesim.rheology.closed_form import step_response
from tissuesim.simulate import simulate

OUT = Path(__file__).resolve().parent / "results" / "reproduce_thesis_fit.json"
DEPTH = 7e-3  # m, strain 0.7 of a 10 mm cylinder (Table 4.1)
HOLD = 1200.0  # s, 20 min of relaxation
SAMPLE = 0.1  # s, the grid on which RMSEs are taken (the data's rate is not given)


def recover(fit: dict) -> dict:
    """Eqs. 4.3-4.7: A = y0 k2, X = k2/b2, B = y0 k1, Y = k1/b1, C = y0 k0."""
    k0, k1, k2 = fit["C_N"] / DEPTH, fit["B_N"] / DEPTH, fit["A_N"] / DEPTH
    return {"k0": k0, "k1": k1, "k2": k2, "b1": k1 / fit["Y_per_s"], "b2": k2 / fit["X_per_s"]}


def hold_force(model: Wiechert, rate: float) -> tuple[np.ndarray, np.ndarray]:
    """Force [N] during the hold, on times [s] counted from the end of the ramp."""
    h = protocols.ramp_hold(DEPTH, rate, HOLD, 1e-3)
    r = simulate(model, h)
    t_end = DEPTH / rate
    t = np.arange(0.0, HOLD + 1e-9, SAMPLE)
    return t, np.interp(t + t_end, r.t, r.force)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--out", type=Path, default=OUT)
    args = parser.parse_args()

    entry = library.get("leong-liver")
    published = entry.model_params()
    recovered = recover(entry.extra["fit"])
    ratios = {k: recovered[k] / v for k, v in published.as_dict().items()}

    t = np.arange(0.0, HOLD + 1e-9, SAMPLE)
    proxy = step_response(published, t, DEPTH)  # Eq. 4.8, stands in for the data
    runs = {}
    for rate in (1e-3, 10e-3):
        _, f = hold_force(published, rate)
        rmse = float(np.sqrt(np.mean((f - proxy) ** 2)))

        def residual(log_ac, rate=rate):
            a, c = np.exp(log_ac)
            m = published.replace(k1=a * published.k1, b1=c * published.b1)
            return hold_force(m, rate)[1] - proxy

        sol = least_squares(residual, np.log([2.0, 1.9]), method="lm", xtol=1e-10)
        a, c = np.exp(sol.x)
        thesis_scaled = residual(np.log([2.0, 1.9]))
        runs[f"{rate * 1e3:g} mm/s"] = {
            "ramp_time_s": DEPTH / rate,
            "rmse_ramp_driven_vs_ideal_step_N": rmse,
            "refit_branch_1": {
                "k1_factor": float(a),
                "b1_factor": float(c),
                "rmse_N": float(np.sqrt(np.mean(sol.fun**2))),
            },
            "thesis_factors_2_1.9_rmse_N": float(np.sqrt(np.mean(thesis_scaled**2))),
        }
    result = {
        "script": "reproduce_thesis_fit",
        "recovered_from_curve_fit": recovered,
        "published_table_4_1": published.as_dict(),
        "recovered_over_published": ratios,
        "x_inconsistency": (
            f"k2/b2 of the published set is {published.k2 / published.b2:.5g} 1/s, printed X is "
            f"{entry.extra['fit']['X_per_s']:g} 1/s: b2 recovered from X is "
            f"{ratios['b2']:.4g} x the published b2 (one of the two is a typo, docs/thesis.md A1)"
        ),
        "section_4_1_2": runs,
        "thesis": {
            "ideal_step_rmse_N": 0.0329,
            "ramp_driven_rmse_N": 0.5022,
            "refit_rmse_N": 0.0322,
            "refit_factors": [2.0, 1.9],
        },
        "note": "RMSEs are against the ideal-step curve of the published set (Leong's data are "
        "not available); the thesis's are against the data, which that curve matched to 0.0329 N",
    }
    write_json(args.out, result)
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
