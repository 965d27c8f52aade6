"""Regression checks of a tissue model against measured force curves.

:func:`compare_curve` simulates a measured curve's own depth history with a lumped
element (a library entry or parameters) and measures how far the simulated force is
from the measured one; :func:`assert_force_curve_close` is the same check as a test
assertion, for arrays or curve objects. ``tissuesim compare`` is the command-line face
of :func:`compare_curve`; :mod:`tissuesim.testing_plugin` gives pytest a
``measured_curve`` fixture for the curves shipped in ``tests/data``
(docs/regression-testing.md).

Errors are those the fit reports (:func:`tissuesim.fit.results.curve_errors`): RMSE and
largest absolute error [N], and both as a fraction of the curve's peak measured force.
The history is simulated as the fit simulates it (:func:`tissuesim.fit.prepare`:
sub-stepped to at most 20 ms, depth linear between samples), so a fit compared with its
own curve gives exactly the errors the fit printed.
"""

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from tissuesim.curves import Curve, read_curve
from tissuesim.errors import DataFileError, LibraryError, ParameterError
from tissuesim.library import Entry
from tissuesim.paths import PACKAGE_PATH
from tissuesim.rheology import ModelParams

AREA_TOLERANCE = 1e-3
"""Relative difference [-] under which an area given equals an entry's own: an area typed
as printed (4 significant digits) matches."""

MEASURED_PATH = (
    PACKAGE_PATH / "_measured"
    if (PACKAGE_PATH / "_measured").is_dir()
    else PACKAGE_PATH.parent / "tests" / "data"
)
"""Folder of the shipped measured curves: a wheel's ``_measured``, else the repository's
``tests/data`` (an editable install or a source checkout)."""


@dataclass(frozen=True, eq=False)
class CurveComparison:
    """A simulated force curve against a measured one, sample by sample.

    Attributes:
        curve: the measured curve as simulated (:class:`tissuesim.fit.FitCurve`): times
            from its first sample [s], depths [m], measured forces [N].
        simulated: simulated forces at the measured samples [N].
        errors: the fit's per-curve errors (:class:`tissuesim.fit.CurveFit`).
        tissue: the library entry compared (None: parameters given directly).
        params: the lumped parameters simulated (SI).
        area_m2: the specimen face the parameters were scaled to [m^2] (None: lumped as
            stored).
        outside_range: what of the curve lies outside the entry's measured range (text).
    """

    curve: object
    simulated: np.ndarray
    errors: object
    tissue: str | None = None
    params: ModelParams | None = None
    area_m2: float | None = None
    outside_range: tuple[str, ...] = ()

    @property
    def name(self) -> str:
        return self.curve.name

    @property
    def t(self) -> np.ndarray:
        """Times of the samples, from the first one [s]."""
        return self.curve.t

    @property
    def x(self) -> np.ndarray:
        """Depths of the samples [m]."""
        return self.curve.x

    @property
    def measured(self) -> np.ndarray:
        """Measured forces [N]."""
        return self.curve.f

    @property
    def residual(self) -> np.ndarray:
        """Simulated minus measured force [N]."""
        return self.simulated - self.curve.f

    @property
    def peak_N(self) -> float:
        """Largest absolute measured force [N], the scale of the fractions."""
        return self.errors.peak_force_N

    @property
    def rmse_N(self) -> float:
        """Root-mean-square error [N]."""
        return self.errors.rmse_N

    @property
    def rmse_fraction(self) -> float:
        """RMSE over the peak measured force [-]."""
        return self.errors.rmse_fraction_of_peak

    @property
    def max_fraction(self) -> float:
        """Largest absolute error over the peak measured force [-]."""
        return self.errors.max_error_fraction_of_peak

    @property
    def max_N(self) -> float:
        """Largest absolute error [N]."""
        return self.max_fraction * self.peak_N

    @property
    def worst_index(self) -> int:
        """Index of the sample with the largest absolute error."""
        return int(np.argmax(np.abs(self.residual)))

    @property
    def worst_time_s(self) -> float:
        """Time of the worst sample, from the first one [s]."""
        return float(self.t[self.worst_index])

    @property
    def worst_depth_m(self) -> float:
        """Depth of the worst sample [m]."""
        return float(self.x[self.worst_index])

    def exceeded(
        self,
        rmse: float | None = None,
        max: float | None = None,  # the name of the bound on the command line (--max)
        rmse_N: float | None = None,
        max_N: float | None = None,
    ) -> list[str]:
        """The bounds this comparison exceeds, in words (empty: within every one).

        Args:
            rmse, max: bounds on the RMSE and the largest error as fractions of the peak
                measured force [-] (0.01 is 1 %); rmse_N, max_N: the same in [N]. None:
                not checked.
        """
        out = []
        for what, value, bound, unit in (
            ("RMSE", self.rmse_fraction, rmse, "%"),
            ("RMSE", self.rmse_N, rmse_N, "N"),
            ("largest error", self.max_fraction, max, "%"),
            ("largest error", self.max_N, max_N, "N"),
        ):
            if bound is None or value <= bound:
                continue
            if unit == "%":
                out.append(f"{what} {_pct(value)} of peak exceeds {_pct(bound)}")
            else:
                out.append(f"{what} {value:.4g} N exceeds {bound:.4g} N")
        return out

    def describe(self) -> str:
        """One line: both errors in N and % of peak, and where the worst sample is."""
        return (
            f"RMSE {self.rmse_N:.4g} N ({_pct(self.rmse_fraction)} of peak "
            f"{self.peak_N:.4g} N), largest error {self.max_N:.4g} N "
            f"({_pct(self.max_fraction)}) at t = {self.worst_time_s:.4g} s, depth "
            f"{1e3 * self.worst_depth_m:.4g} mm (measured "
            f"{self.measured[self.worst_index]:.4g} N, simulated "
            f"{self.simulated[self.worst_index]:.4g} N)"
        )

    def summary(self) -> dict:
        """JSON-ready description (SI; every value finite)."""
        return {
            "curve": self.name,
            "tissue": self.tissue,
            "model": None if self.params is None else self.params.name,
            "params": None if self.params is None else self.params.as_dict(),
            "area_m2": self.area_m2,
            "samples": int(self.t.size),
            "duration_s": float(self.t[-1] - self.t[0]),
            "peak_depth_m": float(np.max(self.x)),
            "peak_force_N": self.peak_N,
            "rmse_N": self.rmse_N,
            "rmse_fraction_of_peak": self.rmse_fraction,
            "max_error_N": self.max_N,
            "max_error_fraction_of_peak": self.max_fraction,
            "worst_sample": {
                "index": self.worst_index,
                "time_s": self.worst_time_s,
                "depth_m": self.worst_depth_m,
                "measured_N": float(self.measured[self.worst_index]),
                "simulated_N": float(self.simulated[self.worst_index]),
            },
            "outside_measured_range": list(self.outside_range),
        }


def _pct(fraction: float | None) -> str:
    return "" if fraction is None else f"{100 * fraction:.3g} %"


def lumped_params(
    tissue: Entry | ModelParams, area: float | None = None
) -> tuple[ModelParams, str | None, float | None]:
    """The lumped parameters a comparison simulates: (params, entry name, area [m^2]).

    A lumped entry is simulated as stored; ``area`` [m^2], if given, must be its own
    (within :data:`AREA_TOLERANCE`), since lumped values belong to one face. A specific
    entry (per m^2) needs ``area``, the measured specimen's face: its own ``area_m2`` is
    the surface it was derived for, not necessarily the specimen's. Parameters given
    directly are lumped and take no area.

    Raises:
        LibraryError: an area that does not fit the entry.
        ParameterError: ``area`` not finite and > 0, or given with parameters.
    """
    if area is not None and not (math.isfinite(area) and area > 0):
        raise ParameterError("area", f"must be finite and > 0 [m^2], got {area}")
    if isinstance(tissue, ModelParams):
        if area is not None:
            raise ParameterError("area", "parameters given directly are lumped: no area applies")
        return tissue, None, None
    e = tissue
    if e.kind == "specific":
        if area is None:
            raise LibraryError(
                f"tissue {e.name!r} is specific (per m^2): give the area of the measured "
                "specimen's face (--area)"
            )
        return e.model_params(area), e.name, area
    if area is None:
        return e.model_params(), e.name, e.area_m2
    if e.area_m2 is None:
        raise LibraryError(
            f"tissue {e.name!r} holds lumped values of a face of unknown area: an area "
            f"({_mm2(area)}) cannot apply; leave --area out"
        )
    if abs(area - e.area_m2) > AREA_TOLERANCE * e.area_m2:
        raise LibraryError(
            f"tissue {e.name!r} holds lumped values of a {_mm2(e.area_m2)} face, not "
            f"{_mm2(area)}: leave --area out, or compare a specific entry"
        )
    return e.model_params(), e.name, e.area_m2


def _mm2(area: float) -> str:
    return f"{area * 1e6:.5g} mm2"


def compare_curve(
    tissue: Entry | ModelParams | str,
    curve: Curve | str | Path,
    area: float | None = None,
    force: bool = False,
) -> CurveComparison:
    """Simulate ``curve``'s own depth history with ``tissue`` and compare the forces.

    Args:
        tissue: a library entry (or its name) or lumped parameters; see
            :func:`lumped_params` for how ``area`` [m^2] applies.
        curve: a measured curve (:class:`tissuesim.curves.Curve` with forces) or a file
            :func:`tissuesim.curves.read_curve` reads (SI CSV or testing-machine export).
        force: accept an entry marked unusable (given by name).

    Returns:
        The comparison; what of the curve lies outside the entry's measured range is
        reported in ``outside_range``, not refused (the command refuses it).

    Raises:
        DataFileError, ProtocolError: an unreadable curve, one without forces, or one
            that never compresses.
        LibraryError: unknown or unusable entry (unless ``force``); and, with
            ParameterError, see :func:`lumped_params`.
    """
    from tissuesim.fit import prepare  # scipy: imported when used
    from tissuesim.fit.results import curve_errors
    from tissuesim.fit.validation import predict

    if isinstance(tissue, str):
        from tissuesim import library

        tissue = library.get(tissue, force=force)
    params, name, face = lumped_params(tissue, area)
    if not isinstance(curve, Curve):
        curve = read_curve(curve)
    fc = prepare(curve, name=Path(curve.source).name if curve.source else "measured")
    simulated = predict(params, fc)
    outside: tuple[str, ...] = ()
    if isinstance(tissue, Entry) and tissue.validity is not None:
        found = tissue.validity.violations("file", float(np.max(fc.x)))
        outside = tuple(
            f"depth {1e3 * v.value:.4g} mm is beyond the {1e3 * v.high:.4g} mm measured"
            for v in found
        )
    return CurveComparison(
        curve=fc,
        simulated=simulated,
        errors=curve_errors(fc, simulated),
        tissue=name,
        params=params,
        area_m2=face,
        outside_range=outside,
    )


def _samples(obj, what: str) -> tuple[np.ndarray, np.ndarray | None, np.ndarray | None]:
    """(forces [N], times [s] or None, depths [m] or None) of an array or a curve object
    (anything with ``f`` or ``force``, and ``t``, ``x``)."""
    if isinstance(obj, CurveComparison):
        return obj.simulated, obj.t, obj.x
    force = getattr(obj, "force", None)
    force = getattr(obj, "f", None) if force is None else force
    if force is None and not hasattr(obj, "t"):
        force = obj  # an array
        t = x = None
    else:
        t, x = getattr(obj, "t", None), getattr(obj, "x", None)
    if force is None:
        raise DataFileError(f"{what}: the curve has no forces")
    f = np.asarray(force, dtype=float)
    if f.ndim != 1 or f.size == 0:
        raise ParameterError(what, f"forces must be a non-empty 1-D array, got shape {f.shape}")
    as_array = [None if a is None else np.asarray(a, dtype=float) for a in (t, x)]
    return f, as_array[0], as_array[1]


def assert_force_curve_close(
    simulated,
    measured,
    rmse: float | None = None,
    max: float | None = None,  # as ``tissuesim compare --max``
    rmse_N: float | None = None,
    max_N: float | None = None,
) -> CurveComparison:
    """Assert that a simulated force curve is close to a measured one.

    ``simulated`` and ``measured`` are arrays of forces [N] or curve objects (a
    :class:`tissuesim.curves.Curve`, a :class:`tissuesim.simulate.Response`, a
    :class:`CurveComparison`); times and depths come from whichever carries them. When
    both carry times on different grids, the simulated force is interpolated (linearly)
    at the measured times, which its times must span; the clocks must be the same
    (both from the start of the history, for instance).

    Args:
        rmse, max: bounds on the RMSE and the largest absolute error as fractions of the
            peak measured force [-] (0.01 is 1 %); rmse_N, max_N: the same in [N]. At
            least one is required.

    Returns:
        The comparison (for more checks).

    Raises:
        AssertionError: a bound is exceeded; the message gives both errors in N and % of
            peak and where the worst sample is (index, time, depth).
        ParameterError: no bound, mismatched lengths, or times that do not span.
    """
    from tissuesim.fit import FitCurve  # scipy: imported when used
    from tissuesim.fit.results import curve_errors

    bounds = {"rmse": rmse, "max": max, "rmse_N": rmse_N, "max_N": max_N}
    if all(v is None for v in bounds.values()):
        raise ParameterError("bounds", "give at least one of rmse, max, rmse_N, max_N")
    for k, v in bounds.items():
        if v is not None and not (math.isfinite(v) and v >= 0):
            raise ParameterError(k, f"must be finite and >= 0, got {v}")
    f_sim, t_sim, x_sim = _samples(simulated, "simulated")
    f_meas, t_meas, x_meas = _samples(measured, "measured")
    t = t_meas if t_meas is not None else t_sim
    x = x_meas if x_meas is not None else x_sim
    if (
        t_sim is not None
        and t_meas is not None
        and not (t_sim.shape == t_meas.shape and np.array_equal(t_sim, t_meas))
    ):
        if not (t_sim[0] <= t_meas[0] and t_meas[-1] <= t_sim[-1]):
            raise ParameterError(
                "simulated",
                f"its times {t_sim[0]:.4g}..{t_sim[-1]:.4g} s do not span the "
                f"measured {t_meas[0]:.4g}..{t_meas[-1]:.4g} s",
            )
        f_sim = np.interp(t_meas, t_sim, f_sim)
    if f_sim.shape != f_meas.shape:
        raise ParameterError(
            "simulated", f"{f_sim.size} forces against {f_meas.size} measured ones"
        )
    n = f_meas.size
    t = np.arange(n, dtype=float) if t is None else t
    x = np.full(n, math.nan) if x is None else x
    peak = float(np.max(np.abs(f_meas)))
    if not peak > 0:
        raise ParameterError("measured", "the measured force is zero everywhere: no scale")
    fc = FitCurve(name="measured", t_sim=t, x_sim=x, at=np.arange(n), f=f_meas, peak=peak)
    cmp = CurveComparison(curve=fc, simulated=f_sim, errors=curve_errors(fc, f_sim))
    failed = cmp.exceeded(rmse, max, rmse_N, max_N)
    if failed:
        where = f"sample {cmp.worst_index}"
        if t_meas is not None or t_sim is not None:
            where += f", t = {cmp.worst_time_s:.6g} s"
        if not math.isnan(cmp.worst_depth_m):
            where += f", depth {1e3 * cmp.worst_depth_m:.6g} mm"
        raise AssertionError(
            f"force curves differ ({'; '.join(failed)}): RMSE {cmp.rmse_N:.4g} N = "
            f"{_pct(cmp.rmse_fraction)} of peak {cmp.peak_N:.4g} N; largest error "
            f"{cmp.max_N:.4g} N = {_pct(cmp.max_fraction)} of peak, at {where} (measured "
            f"{f_meas[cmp.worst_index]:.6g} N, simulated {f_sim[cmp.worst_index]:.6g} N)"
        )
    return cmp


def measured_curve_names() -> list[str]:
    """Names of the shipped measured curves, ``folder/stem`` (e.g.
    ``ecoflex-specimens/EF30_0T_A2``); empty when the data are not installed."""
    if not MEASURED_PATH.is_dir():
        return []
    return sorted(
        f"{p.parent.name}/{p.stem}"
        for p in MEASURED_PATH.glob("*/*.csv")
        if (p.parent / "SOURCE.md").is_file()
    )


def measured_curve(name: str) -> Curve:
    """A shipped measured curve by name (``folder/stem``, see :func:`measured_curve_names`;
    the folder's SOURCE.md says where it comes from and its licence), SI.

    Raises:
        DataFileError: unknown name, or the data are not installed.
    """
    names = measured_curve_names()
    if not names:
        raise DataFileError(
            f"the measured curves are not installed (looked in {MEASURED_PATH}): use a source "
            "checkout or an editable install"
        )
    stem = name.removesuffix(".csv")
    if stem not in names:
        raise DataFileError(f"unknown measured curve {name!r} (known: {', '.join(names)})")
    return read_curve(MEASURED_PATH / f"{stem}.csv")


__all__ = [
    "AREA_TOLERANCE",
    "MEASURED_PATH",
    "CurveComparison",
    "assert_force_curve_close",
    "compare_curve",
    "lumped_params",
    "measured_curve",
    "measured_curve_names",
]
