"""tissuesim: robotic palpation of viscoelastic soft tissue.

SI units everywhere inside: [m], [s], [N], [N/m], [N s/m], [1/m], [m^2].

The entry points are imported on first use (PEP 562), so that ``import tissuesim`` and the
command line start fast (no MuJoCo, no numba)::

    import tissuesim as ts

    protocol = ts.Protocol("ramp-hold", depth=3e-3, rate=1e-3, hold=1.0)  # [m, m/s, s]
    job = ts.PalpationJob("beef-liver-nonlinear-specific", protocol, arm="mocap")
    warnings = job.check()  # refusals raise a TissueSimError
    print(job.run().summary()["peak_force_N"])
"""

from tissuesim.errors import TissueSimError

__version__ = "0.2.0"

_LAZY = {
    "PalpationJob": ("tissuesim.jobs.palpate", "PalpationJob"),
    "ScanningJob": ("tissuesim.jobs.scan", "ScanningJob"),
    "ForceControlJob": ("tissuesim.jobs.control", "ForceControlJob"),
    "Tissue": ("tissuesim.jobs.tissue", "Tissue"),
    "Protocol": ("tissuesim.jobs.protocol", "Protocol"),
    "Palpation": ("tissuesim.palpation", "Palpation"),
    "palpate": ("tissuesim.palpation", "palpate"),
    "SceneSpec": ("tissuesim.scene", "SceneSpec"),
    "GridSpec": ("tissuesim.tissue.grid", "GridSpec"),
    "Indenter": ("tissuesim.indenters", "Indenter"),
    "compare": ("tissuesim.testing", "compare_curve"),
    "library": ("tissuesim.library", None),
    "protocols": ("tissuesim.protocols", None),
    "jobs": ("tissuesim.jobs", None),
}
"""Public name -> (module, attribute; None: the module itself)."""

__all__ = ["TissueSimError", "__version__", *sorted(_LAZY)]


def __getattr__(name: str):
    if name not in _LAZY:
        raise AttributeError(f"module 'tissuesim' has no attribute {name!r}")
    module, attr = _LAZY[name]
    value = __import__(module, fromlist=["_"])  # the submodule itself (no importlib to load)
    if attr is not None:
        value = getattr(value, attr)
    globals()[name] = value  # later look-ups skip this function
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_LAZY))
