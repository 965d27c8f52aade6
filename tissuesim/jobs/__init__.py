"""Jobs as objects: what a command runs, with its rules (checks, warnings, summary).

- :mod:`tissuesim.jobs.tissue`: :class:`Tissue`, a job's tissue (library entry, map, or
  parameters that say they are specific or lumped);
- :mod:`tissuesim.jobs.protocol`: :class:`Protocol`, the protocol as given (SI), and the
  sample budget;
- :mod:`tissuesim.jobs.validity`: the measured range a job is checked against;
- :mod:`tissuesim.jobs.palpate`: :class:`PalpationJob` (``tissuesim palpate``);
- :mod:`tissuesim.jobs.scan`: :class:`ScanningJob` (``tissuesim scan``);
- :mod:`tissuesim.jobs.control`: :class:`ForceControlJob` (``tissuesim control``);
- :mod:`tissuesim.jobs.teleop`: :class:`TeleopJob` (``tissuesim teleop``) and
  :class:`TeleopStudyJob` (``tissuesim teleop --study``).

A job is built from library entries, ``check(force=False)`` raises its refusals (typed
errors of :mod:`tissuesim.errors`) and returns its warnings, ``run()`` gives a result
whose ``summary()`` is what the command's ``--json`` prints. The names are imported on
first use (PEP 562), so that the command line's start does not pay for MuJoCo.
"""

_NAMES = {
    "Tissue": "tissue",
    "Protocol": "protocol",
    "PalpationJob": "palpate",
    "PalpationResult": "palpate",
    "ScanningJob": "scan",
    "ScanningResult": "scan",
    "ForceControlJob": "control",
    "ForceControlResult": "control",
    "TeleopJob": "teleop",
    "TeleopResult": "teleop",
    "TeleopStudyJob": "teleop",
    "TeleopStudyResult": "teleop",
}

__all__ = sorted(_NAMES)


def __getattr__(name: str):
    if name in _NAMES:
        return getattr(__import__(f"tissuesim.jobs.{_NAMES[name]}", fromlist=["_"]), name)
    raise AttributeError(f"module 'tissuesim.jobs' has no attribute {name!r}")
