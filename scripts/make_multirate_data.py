"""Synthetic multi-rate ramp-and-hold curves for leave-one-out validation (tests/data).

No public measured ramp-and-hold data spanning three decades of rate with a
clear licence was found (docs/fitting.md says where we looked), so these are
synthetic. Two sets:

- ``nonlinear-wiechert`` (``tests/data/synthetic-multirate/``): the thesis's
  nonlinear Wiechert set for beef liver (Table 4.4, the library's
  ``beef-liver-nonlinear``) ramped to 3 mm at 3, 30, 300 and 3000 mm/min and held
  30 s, integrated by the independent reference integrator
  (:mod:`tissuesim.rheology.reference`: solve_ivp on the thesis's equations, never
  the engine), sampled at 50 Hz (every ramp corner is a sample), with Gaussian
  noise of 0.5 mN (seed 15; 0.25 % of the peak force). A law one fitted family
  (the nonlinear Wiechert) contains exactly.
- ``power-law`` (``tests/data/synthetic-multirate/power-law/``): a law no fitted
  family contains exactly, Fung's QLV with an exponential elastic response and a
  power-law reduced relaxation function,
  ``F(t) = int_0^t G(t - s) d sigma_e(x(s))``, ``sigma_e(x) = A (e^(B x) - 1)``,
  ``G(t) = g_inf + (1 - g_inf) (1 + t / t0)^-alpha``, with round, liver-like
  values chosen before any fit (A = 20 mN, B = 800 /m, g_inf = 0.25, alpha = 0.35,
  t0 = 5 ms: about 0.2 N at 3 mm, relaxing as a power of time from 5 ms on). Ramps
  to 3 mm in 0.1, 1, 10 and 100 s (three decades), each held 100 s, sampled at
  50 Hz; the convolution integrated by adaptive quadrature (scipy's ``quad``,
  relative tolerance 1e-10, no time stepping); Gaussian noise of 0.25 % of the
  largest peak (seed 25).

Writes SI CSV files (``time_s, depth_m, force_N, truth_N``) and prints what it wrote.
"""

import argparse
import math
from pathlib import Path

import numpy as np

from tissuesim import library, protocols
from tissuesim.outputs import write_csv
from tissuesim.rheology.reference import reference_force

ROOT = Path(__file__).resolve().parent.parent
OUT = ROOT / "tests" / "data" / "synthetic-multirate"
RATES_MM_MIN = (3.0, 30.0, 300.0, 3000.0)
DEPTH_M, HOLD_S, DT_S, NOISE_N, SEED = 3e-3, 30.0, 0.02, 5e-4, 15

POWER_LAW = {"A": 0.02, "B": 800.0, "g_inf": 0.25, "alpha": 0.35, "t0": 5e-3}
"""The power-law set's truth (A [N], B [1/m], g_inf, alpha, t0 [s]): see the docstring."""
RAMPS_S = (0.1, 1.0, 10.0, 100.0)
POWER_HOLD_S, POWER_NOISE_FRACTION, POWER_SEED = 100.0, 2.5e-3, 25


def power_law_force(t: np.ndarray, depth: float, ramp: float, law: dict) -> np.ndarray:
    """The power-law QLV force [N] at times ``t`` [s] of a ramp to ``depth`` [m] over
    ``ramp`` [s], then held, from rest: the convolution by quadrature."""
    from scipy.integrate import quad

    a, b, g_inf, alpha, t0 = (law[k] for k in ("A", "B", "g_inf", "alpha", "t0"))
    v = depth / ramp

    def relaxation(u: float) -> float:
        return g_inf + (1 - g_inf) * (1 + u / t0) ** -alpha

    out = np.empty(t.size)
    for i, ti in enumerate(t):
        end = min(ti, ramp)
        if end <= 0:
            out[i] = 0.0
            continue
        # in u = t - s, the relaxation varies fastest near u = 0: split there
        lo, hi = ti - end, ti
        cut = min(hi, lo + 50 * t0)
        f = lambda u, ti=ti: relaxation(u) * a * b * v * math.exp(b * v * (ti - u))  # noqa: E731
        total = quad(f, lo, cut, epsabs=0.0, epsrel=1e-10, limit=200)[0]
        if hi > cut:
            total += quad(f, cut, hi, epsabs=0.0, epsrel=1e-10, limit=200)[0]
        out[i] = total
    return out


def write_power_law(out: Path) -> None:
    out.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(POWER_SEED)
    histories = [protocols.ramp_hold(DEPTH_M, DEPTH_M / r, POWER_HOLD_S, DT_S) for r in RAMPS_S]
    truths = [
        power_law_force(h.t, DEPTH_M, r, POWER_LAW) for h, r in zip(histories, RAMPS_S, strict=True)
    ]
    noise = POWER_NOISE_FRACTION * max(f.max() for f in truths)
    for ramp, h, f in zip(RAMPS_S, histories, truths, strict=True):
        noisy = f + rng.normal(0.0, noise, f.size)
        path = out / f"ramp-hold-{ramp:g}s.csv"
        write_csv(path, {"time_s": h.t, "depth_m": h.x, "force_N": noisy, "truth_N": f})
        print(f"{path}: {h.t.size} samples, peak {f.max():.4g} N, noise {noise:.3g} N")


def write_nonlinear_wiechert(out: Path) -> None:
    truth = library.get("beef-liver-nonlinear").model_params()
    rng = np.random.default_rng(SEED)
    out.mkdir(parents=True, exist_ok=True)
    for rate in RATES_MM_MIN:
        h = protocols.ramp_hold(DEPTH_M, rate * 1e-3 / 60, HOLD_S, DT_S)
        f = reference_force(truth, h)
        noisy = f + rng.normal(0.0, NOISE_N, f.size)
        path = out / f"ramp-hold-{rate:g}mm-min.csv"
        write_csv(path, {"time_s": h.t, "depth_m": h.x, "force_N": noisy, "truth_N": f})
        print(f"{path}: {h.t.size} samples, peak {f.max():.4g} N")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--out", type=Path, default=OUT)
    parser.add_argument(
        "--set", choices=("nonlinear-wiechert", "power-law", "both"), default="both"
    )
    args = parser.parse_args()
    if args.set in ("nonlinear-wiechert", "both"):
        write_nonlinear_wiechert(args.out)
    if args.set in ("power-law", "both"):
        write_power_law(args.out / "power-law")


if __name__ == "__main__":
    main()
