"""The command-line contract, table-driven.

Every bad input gives exit code 2, exactly one line on stderr naming the problem, no
traceback and nothing on stdout, and leaves every file and folder as it was (the working
folder, the user library and the temporary folder are snapshotted). The commands run
in-process (``tissuesim.cli.main``); subprocesses only where the point is the console
script, a signal or a resource limit.
"""

import hashlib
import json
import os
import resource
import signal
import socket
import stat
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from tissuesim.cli import build_parser, main

MOCAP = ["--arm", "mocap", "--grid", "2"]  # a palpation that should never start, kept tiny
SCAN = ["--arm", "mocap", "--points", "2"]  # a scan that should never start
LIVER = ["--tissue", "beef-liver-nonlinear"]  # Table 4.4, lumped on 400 mm^2, to 4 mm
KELVIN = ["--model", "kelvin", "--param", "k0=1N/m", "--param", "k1=1N/m", "--param", "b1=1Ns/m"]
PROC = Path("/proc").is_dir()

BAD = [
    # ---------------------------------------------------------------- top level
    ("no-command", [], "required: command"),
    ("unknown-command", ["bogus"], "invalid choice"),
    ("unknown-option", ["simulate", "--bogus", "1"], "unrecognized arguments"),
    # ------------------------------------------------------- simulate: tissue
    ("tissue-unknown", ["simulate", "--tissue", "pork"], "unknown tissue 'pork'"),
    ("model-unknown", ["simulate", "--model", "burgers"], "unknown model"),
    ("model-missing-param", ["simulate", *KELVIN[:6]], "'b1': missing"),
    (
        "model-negative-param",
        ["simulate", *KELVIN[:2], "--param", "k0=-1N/m", *KELVIN[4:]],
        "'k0': must be > 0",
    ),
    ("param-nan", ["simulate", "--model", "kelvin", "--param", "k0=nanN/m"], "k0"),
    ("param-without-model", ["simulate", "--param", "k1=1N/m"], "--param needs --model"),
    ("param-no-equals", ["simulate", "--tissue", "beef-liver-A", "--param", "k1"], "NAME=VALUE"),
    ("param-unknown-name", ["simulate", *KELVIN, "--param", "zeta=1N/m"], "unknown quantity"),
    (
        "param-wrong-unit",
        ["simulate", "--model", "kelvin", "--param", "k0=1Ns/m"],
        "not a stiffness",
    ),
    (
        "param-overflow",
        ["simulate", "--tissue", "beef-liver-nonlinear", "--param", "kappa0=1e6/m"],
        "outside the model's validity",
    ),
    ("model-and-tissue", ["simulate", *KELVIN, "--tissue", "beef-liver-A"], "either --tissue"),
    ("model-with-area", ["simulate", *KELVIN, "--area", "400mm2"], "--area applies"),
    ("model-with-force", ["simulate", *KELVIN, "--force"], "--force applies"),
    ("area-zero", ["simulate", "--area", "0mm2"], "must be > 0"),
    ("area-negative", ["simulate", "--area", "-400mm2"], "must be > 0"),
    ("unusable", ["simulate", "--tissue", "phase1-E-chicken-liver"], "unusable"),
    # ----------------------------------------------------- simulate: protocol
    ("depth-no-unit", ["simulate", "--depth", "4"], "no unit"),
    ("rate-wrong-unit", ["simulate", "--rate", "4mm"], "not a rate unit"),
    ("angle-grammar", ["simulate", "--depth", "4deg"], "not a length unit"),
    ("depth-negative", ["simulate", "--depth", "-4mm"], "--depth must be > 0"),
    ("depth-negative-equals", ["simulate", "--depth=-4mm"], "--depth must be > 0"),
    ("depth-zero", ["simulate", "--depth", "0mm"], "--depth must be > 0"),
    ("rate-zero", ["simulate", "--rate", "0mm/min"], "--rate must be > 0"),
    ("rate-negative", ["simulate", "--rate", "-100mm/min"], "--rate must be > 0"),
    ("hold-negative", ["simulate", "--hold", "-1s"], "--hold must be >= 0"),
    ("step-hold-zero", ["simulate", "--protocol", "step", "--hold", "0s"], "--hold must be > 0"),
    ("dt-zero", ["simulate", "--dt", "0ms"], "--dt must be > 0"),
    ("dt-negative", ["simulate", "--dt", "-1ms"], "--dt must be > 0"),
    ("dt-not-finite", ["simulate", "--dt", "1e999s"], "not finite"),
    ("step-with-rate", ["simulate", "--protocol", "step", "--rate", "1mm/s"], "no effect"),
    ("ramp-with-hold", ["simulate", "--protocol", "ramp", "--hold", "1s"], "no effect"),
    ("cycles-without-cycle", ["simulate", "--cycles", "2"], "no effect"),
    ("cycles-zero", ["simulate", "--protocol", "cycle", "--cycles", "0"], "must be >= 1"),
    ("cycles-not-int", ["simulate", "--protocol", "cycle", "--cycles", "two"], "invalid int"),
    ("protocol-unknown", ["simulate", "--protocol", "zigzag"], "invalid choice"),
    ("file-flag-missing", ["simulate", "--protocol", "file"], "needs --file"),
    ("file-without-protocol", ["simulate", "--file", "h.csv"], "only with --protocol file"),
    ("file-missing", ["simulate", "--protocol", "file", "--file", "missing.csv"], "no such file"),
    ("file-bad", ["simulate", "--protocol", "file", "--file", "bad.csv"], "not a number"),
    (
        "file-with-dt",
        ["simulate", "--protocol", "file", "--file", "h.csv", "--dt", "1ms"],
        "no effect",
    ),
    (
        "file-deeper-than-tissue",
        ["simulate", "--protocol", "file", "--file", "deep.csv"],
        "thickness",
    ),
    # ------------------------------------------ simulate: measured range, size
    ("depth-outside-range", ["simulate", "--depth", "6mm"], "use --force"),
    ("depth-beyond-thickness", ["simulate", "--depth", "40mm", "--force"], "thickness"),
    ("rate-outside-range", ["simulate", "--rate", "10m/s"], "use --force"),
    ("hold-outside-range", ["simulate", "--hold", "1e9s"], "use --force"),
    (
        "step-not-measured",
        ["simulate", "--tissue", "beef-liver-nonlinear-rampstep", "--protocol", "step"],
        "ideal step",
    ),
    ("default-hold-outside-range", ["simulate", "--tissue", "phase2-2"], "hold 60 s"),
    ("samples-hold", ["simulate", "--hold", "1e9s", "--force"], "samples"),
    ("samples-dt", ["simulate", "--dt", "1us", "--hold", "100s"], "samples"),
    ("samples-cycles", ["simulate", "--protocol", "cycle", "--cycles", "1000000000"], "samples"),
    ("samples-model", ["simulate", *KELVIN, "--hold", "1e9s"], "samples"),
    # ------------------------------------------------------ simulate: outputs
    ("no-plot-and-plot", ["simulate", "--no-plot", "--plot", "x.png"], "contradict"),
    ("plot-jpg", ["simulate", "--plot", "x.jpg"], "must end in .png"),
    ("plot-no-suffix", ["simulate", "--plot", "x"], "must end in .png"),
    ("out-missing-folder", ["simulate", "--out", "/nonexistent/dir/x.csv"], "does not exist"),
    ("out-folder", ["simulate", "--out", "folder"], "is a folder"),
    ("out-empty", ["simulate", "--out", ""], "must not be empty"),
    ("plot-empty", ["simulate", "--plot", ""], "must not be empty"),
    ("out-socket", ["simulate", "--out", "sock"], "special file"),
    ("out-broken-link", ["simulate", "--out", "dangling"], "broken symbolic link"),
    (
        "out-and-plot-same-file",
        ["simulate", "--out", "same.png", "--plot", "same.png"],
        "both name",
    ),
    (
        "out-is-the-input",
        ["simulate", "--protocol", "file", "--file", "h.csv", "--out", "h.csv"],
        "also an input",
    ),
    ("existing-output-kept", ["simulate", "--out", "keep.csv", "--depth", "-4mm"], "--depth"),
    ("default-folder-not-left", ["simulate", "--tissue", "pork"], "unknown tissue"),
    ("rerun-suffix", ["simulate", "--rerun", "save:x.txt"], "must end in .rrd"),
    ("rerun-empty", ["simulate", "--rerun", "save:"], "expected save:FILE.rrd"),
    ("rerun-unknown", ["simulate", "--rerun", "tcp://nowhere"], "expected save:FILE.rrd"),
    ("rerun-missing-folder", ["simulate", "--rerun", "save:/nonexistent/x.rrd"], "does not exist"),
    # -------------------------------------------------------------- palpate
    ("palpate-dt-removed", ["palpate", *MOCAP, "--dt", "1ms"], "unrecognized arguments: --dt"),
    ("palpate-depth-negative", ["palpate", *MOCAP, "--depth", "-4mm"], "--depth must be > 0"),
    ("palpate-depth-thickness", ["palpate", *MOCAP, "--depth", "25mm", "--force"], "thickness"),
    ("palpate-depth-range", ["palpate", *MOCAP, "--depth", "6mm"], "use --force"),
    ("palpate-rate-range", ["palpate", *MOCAP, "--rate", "100mm/s"], "use --force"),
    ("palpate-samples", ["palpate", *MOCAP, "--hold", "1e9s", "--force"], "samples"),
    (
        "palpate-frames",
        ["palpate", "--arm", "mocap", "--grid", "256", "--hold", "100s"],
        "--rerun-every",
    ),
    ("palpate-rerun-every-zero", ["palpate", *MOCAP, "--rerun-every", "0"], "must be >= 1"),
    ("palpate-rerun-every-negative", ["palpate", *MOCAP, "--rerun-every", "-3"], "must be >= 1"),
    (
        "palpate-rerun-every-off",
        ["palpate", *MOCAP, "--rerun", "off", "--rerun-every", "5"],
        "no effect",
    ),
    ("palpate-grid-zero", ["palpate", "--arm", "mocap", "--grid", "0"], "grid"),
    ("palpate-grid-huge", ["palpate", "--arm", "mocap", "--grid", "1000"], "grid"),
    ("palpate-cell-negative", ["palpate", *MOCAP, "--cell", "-1mm"], "cell size"),
    ("palpate-lateral-negative", ["palpate", *MOCAP, "--lateral", "-1N/m"], "lateral"),
    ("palpate-indenter-size-zero", ["palpate", *MOCAP, "--indenter-size", "0mm"], "indenter size"),
    ("palpate-no-area", ["palpate", *MOCAP, "--tissue", "phase2-2"], "no reference area"),
    ("palpate-unusable", ["palpate", *MOCAP, "--tissue", "phase1-E-chicken-liver"], "unusable"),
    ("palpate-step", ["palpate", *MOCAP, "--protocol", "step"], "invalid choice"),
    ("palpate-arm-unknown", ["palpate", "--arm", "kuka"], "invalid choice"),
    (
        "palpate-file-offset",
        ["palpate", *MOCAP, "--protocol", "file", "--file", "offset.csv"],
        "starts at the surface",
    ),
    ("palpate-no-plot-and-plot", ["palpate", *MOCAP, "--no-plot", "--plot", "p.png"], "contradict"),
    (
        "palpate-rerun-missing-folder",
        ["palpate", *MOCAP, "--rerun", "save:/nonexistent/x.rrd"],
        "does not exist",
    ),
    ("palpate-out-folder", ["palpate", *MOCAP, "--out", "folder"], "is a folder"),
    ("palpate-map-missing", ["palpate", *MOCAP, "--tissue-map", "missing.toml"], "no such file"),
    ("palpate-map-not-toml", ["palpate", *MOCAP, "--tissue-map", "h.csv"], "not a valid TOML"),
    (
        "palpate-map-and-tissue",
        ["palpate", *MOCAP, "--tissue-map", "liver-metastasis", "--tissue", "beef-liver-A"],
        "not both",
    ),
    (
        "palpate-map-is-the-out",
        ["palpate", *MOCAP, "--tissue-map", "h.csv", "--out", "h.csv"],
        "not a valid TOML",
    ),
    # ----------------------------------------------------------------- scan
    ("scan-points-zero", ["scan", *SCAN, "--points", "0"], "--points"),
    ("scan-points-text", ["scan", *SCAN, "--points", "nine"], "--points"),
    (
        "scan-depth-and-force",
        ["scan", *SCAN, "--depth", "3mm", "--target-force", "4mN"],
        "either --depth or --target-force",
    ),
    ("scan-depth-beyond-sphere", ["scan", *SCAN, "--depth", "3.5mm"], "beyond its radius"),
    (
        "scan-depth-range",
        ["scan", *SCAN, "--indenter-size", "5mm", "--depth", "4.5mm"],
        "use --force",
    ),
    ("scan-depth-negative", ["scan", *SCAN, "--depth", "-3mm"], "--depth must be > 0"),
    ("scan-depth-no-unit", ["scan", *SCAN, "--depth", "3"], "no unit"),
    ("scan-hold-negative", ["scan", *SCAN, "--hold", "-1s"], "--hold must be >= 0"),
    ("scan-rate-range", ["scan", *SCAN, "--rate", "100mm/s"], "use --force"),
    ("scan-beyond-patch", ["scan", *SCAN, "--points", "20", "--spacing", "2mm"], "beyond the"),
    ("scan-max-depth-no-force", ["scan", *SCAN, "--max-depth", "2mm"], "--target-force scan"),
    ("scan-speed-raster", ["scan", *SCAN, "--speed", "5mm/s"], "sliding scan only"),
    (
        "scan-force-too-strong",
        ["scan", *SCAN, "--mode", "sliding", "--target-force", "1N"],
        "cannot press",
    ),
    ("scan-fit-unknown", ["scan", *SCAN, "--fit", "burgers"], "unknown model"),
    ("scan-map-missing", ["scan", *SCAN, "--tissue-map", "missing.toml"], "no such file"),
    ("scan-map-not-toml", ["scan", *SCAN, "--tissue-map", "h.csv"], "not a valid TOML"),
    (
        "scan-map-and-tissue",
        ["scan", *SCAN, "--tissue-map", "liver-metastasis", "--tissue", "beef-liver-A"],
        "not both",
    ),
    ("scan-unusable", ["scan", *SCAN, "--tissue", "phase1-E-chicken-liver"], "unusable"),
    ("scan-no-area", ["scan", *SCAN, "--tissue", "phase2-2"], "no reference area"),
    ("scan-samples", ["scan", *SCAN, "--hold", "1000s", "--force"], "samples"),
    ("scan-grid-huge", ["scan", "--arm", "mocap", "--grid", "1000"], "grid"),
    ("scan-out-folder", ["scan", *SCAN, "--out", "folder"], "is a folder"),
    ("scan-trace-folder", ["scan", *SCAN, "--trace", "folder"], "is a folder"),
    ("scan-trace-is-the-out", ["scan", *SCAN, "--trace", "x.csv", "--out", "x.csv"], "both name"),
    ("scan-trace-empty", ["scan", *SCAN, "--trace", ""], "must not be empty"),
    ("scan-trace-broken-link", ["scan", *SCAN, "--trace", "dangling"], "broken symbolic link"),
    ("scan-plot-jpg", ["scan", *SCAN, "--plot", "s.jpg"], "must end in .png"),
    ("scan-no-plot-and-plot", ["scan", *SCAN, "--no-plot", "--plot", "s.png"], "contradict"),
    ("scan-rerun-suffix", ["scan", *SCAN, "--rerun", "save:s.txt"], "must end in .rrd"),
    ("scan-noise-unknown", ["scan", *SCAN, "--noise", "loud"], "invalid choice"),
    ("scan-mode-unknown", ["scan", *SCAN, "--mode", "zigzag"], "invalid choice"),
    ("scan-arm-unknown", ["scan", "--arm", "ur5"], "invalid choice"),
    # ------------------------------------------------------------------ fit
    ("fit-no-curve", ["fit"], "required: --curve"),
    ("fit-missing-curve", ["fit", "--curve", "missing.csv"], "no such file"),
    ("fit-bad-curve", ["fit", "--curve", "bad.csv"], "not a number"),
    ("fit-unknown-model", ["fit", "--curve", "curve.csv", "--model", "burgers"], "unknown model"),
    ("fit-starts-zero", ["fit", "--curve", "curve.csv", "--starts", "0"], "must be >= 1"),
    ("fit-area-zero", ["fit", "--curve", "curve.csv", "--area", "0mm2"], "must be > 0"),
    ("fit-area-no-unit", ["fit", "--curve", "curve.csv", "--area", "400"], "no unit"),
    ("fit-save-empty", ["fit", "--curve", "curve.csv", "--save-tissue", ""], "tissue name ''"),
    (
        "fit-save-bad-name",
        ["fit", "--curve", "curve.csv", "--save-tissue", "Bad Name"],
        "tissue name",
    ),
    (
        "fit-save-taken",
        ["fit", "--curve", "curve.csv", "--save-tissue", "leong-liver"],
        "already exists",
    ),
    ("fit-plot-jpg", ["fit", "--curve", "curve.csv", "--plot", "f.jpg"], "must end in .png"),
    (
        "fit-plot-is-the-curve",
        ["fit", "--curve", "meas.png", "--plot", "meas.png"],
        "also an input",
    ),
    (
        "fit-cost-conflict",
        ["fit", "--curve", "curve.csv", "--optimizer", "lsq", "--cost", "rmse"],
        "least squares",
    ),
    (
        "fit-spawn-and-bad-curve",
        ["fit", "--curve", "missing.csv", "--rerun", "spawn"],
        "no such file",
    ),
    ("fit-no-plot-option", ["fit", "--curve", "curve.csv", "--no-plot"], "unrecognized"),
    (
        "fit-weighting-unknown",
        ["fit", "--curve", "curve.csv", "--weighting", "abs"],
        "invalid choice",
    ),
    ("fit-height-no-unit", ["fit", "--curve", "curve.csv", "--height", "30"], "no unit"),
    ("fit-height-zero", ["fit", "--curve", "curve.csv", "--height", "0mm"], "must be > 0"),
    (
        "fit-branches-fixed",
        ["fit", "--curve", "curve.csv", "--model", "kelvin", "--branches", "2"],
        "--branches has no effect",
    ),
    (
        "fit-branches-zero",
        ["fit", "--curve", "curve.csv", "--model", "qlv", "--branches", "0"],
        "must be >= 1",
    ),
    (
        "fit-steps-without-posterior",
        ["fit", "--curve", "curve.csv", "--steps", "100"],
        "only with --posterior",
    ),
    (
        "fit-corner-without-posterior",
        ["fit", "--curve", "curve.csv", "--corner", "c.png"],
        "only with --posterior",
    ),
    (
        "fit-prior-unknown",
        ["fit", "--curve", "curve.csv", "--posterior", "--prior", "flat"],
        "invalid choice",
    ),
    (
        "fit-walkers-one",
        ["fit", "--curve", "curve.csv", "--posterior", "--walkers", "1"],
        "must be >= 2",
    ),
    (
        "fit-steps-few",
        ["fit", "--curve", "curve.csv", "--posterior", "--steps", "5"],
        "must be >= 20",
    ),
    (
        "fit-corner-jpg",
        ["fit", "--curve", "curve.csv", "--posterior", "--corner", "c.jpg"],
        "must end in .png",
    ),
    (
        "fit-corner-is-the-plot",
        ["fit", "--curve", "curve.csv", "--posterior", "--corner", "f.png", "--plot", "f.png"],
        "both name",
    ),
    (
        "fit-validate-one-curve",
        ["fit", "--curve", "curve.csv", "--validate", "loo"],
        "at least two --curve",
    ),
    (
        "fit-validate-unknown",
        ["fit", "--curve", "curve.csv", "--validate", "kfold"],
        "invalid choice",
    ),
    (
        "fit-save-qlv",
        ["fit", "--curve", "curve.csv", "--model", "qlv", "--save-tissue", "q"],
        "does not map onto the tissue network",
    ),
    # -------------------------------------------------------------- compare
    ("compare-no-tissue", ["compare", "--curve", "curve.csv"], "required: --tissue"),
    ("compare-no-curve", ["compare", *LIVER], "required: --curve"),
    (
        "compare-unknown-tissue",
        ["compare", "--tissue", "pork", "--curve", "curve.csv"],
        "unknown tissue 'pork'",
    ),
    (
        "compare-unusable",
        ["compare", "--tissue", "phase1-E-chicken-liver", "--curve", "curve.csv"],
        "unusable",
    ),
    ("compare-curve-missing", ["compare", *LIVER, "--curve", "missing.csv"], "no such file"),
    ("compare-curve-bad", ["compare", *LIVER, "--curve", "bad.csv"], "not a number"),
    ("compare-curve-no-force", ["compare", *LIVER, "--curve", "h.csv"], "missing column 'force_N'"),
    ("compare-curve-not-a-curve", ["compare", *LIVER, "--curve", "keep.csv"], "neither an SI CSV"),
    ("compare-curve-zero-force", ["compare", *LIVER, "--curve", "zero.csv"], "zero everywhere"),
    ("compare-rmse-no-unit", ["compare", *LIVER, "--curve", "curve.csv", "--rmse", "1"], "no unit"),
    (
        "compare-rmse-not-a-percentage",
        ["compare", *LIVER, "--curve", "curve.csv", "--rmse", "one%"],
        "not a percentage",
    ),
    (
        "compare-rmse-zero",
        ["compare", *LIVER, "--curve", "curve.csv", "--rmse", "0%"],
        "must be finite and > 0",
    ),
    (
        "compare-rmse-nan",
        ["compare", *LIVER, "--curve", "curve.csv", "--rmse", "nan%"],
        "must be finite and > 0",
    ),
    (
        "compare-max-negative",
        ["compare", *LIVER, "--curve", "curve.csv", "--max", "-5%"],
        "must be finite and > 0",
    ),
    (
        "compare-max-wrong-unit",
        ["compare", *LIVER, "--curve", "curve.csv", "--max", "5mm"],
        "not a force unit",
    ),
    (
        "compare-area-zero",
        ["compare", *LIVER, "--curve", "curve.csv", "--area", "0mm2"],
        "must be > 0",
    ),
    (
        "compare-area-not-its-own",
        ["compare", *LIVER, "--curve", "curve.csv", "--area", "1963.5mm2"],
        "lumped values of a 400 mm2 face, not 1963.5",
    ),
    (
        "compare-area-unknown-face",
        ["compare", "--tissue", "phase2-2", "--curve", "curve.csv", "--area", "400mm2"],
        "unknown area",
    ),
    (
        "compare-specific-no-area",
        ["compare", "--tissue", "beef-liver-nonlinear-specific", "--curve", "curve.csv"],
        "is specific",
    ),
    ("compare-beyond-range", ["compare", *LIVER, "--curve", "deep-curve.csv"], "use --force"),
    (
        "compare-csv-is-the-curve",
        ["compare", *LIVER, "--curve", "curve.csv", "--csv", "curve.csv"],
        "also an input",
    ),
    (
        "compare-csv-folder",
        ["compare", *LIVER, "--curve", "curve.csv", "--csv", "folder"],
        "is a folder",
    ),
    (
        "compare-csv-empty",
        ["compare", *LIVER, "--curve", "curve.csv", "--csv", ""],
        "--csv: the file name must not be empty",
    ),
    (
        "compare-csv-and-plot",
        ["compare", *LIVER, "--curve", "curve.csv", "--csv", "same.png", "--plot", "same.png"],
        "--csv and --plot both name",
    ),
    (
        "compare-plot-jpg",
        ["compare", *LIVER, "--curve", "curve.csv", "--plot", "c.jpg"],
        "must end in .png",
    ),
    (
        "compare-no-plot-option",
        ["compare", *LIVER, "--curve", "curve.csv", "--no-plot"],
        "unrecognized",
    ),
    (
        "compare-rerun-suffix",
        ["compare", *LIVER, "--curve", "curve.csv", "--rerun", "save:c.txt"],
        "must end in .rrd",
    ),
    # -------------------------------------------------------------- control
    ("control-unknown-tissue", ["control", "--tissue", "pork"], "unknown tissue"),
    ("control-linear-tissue", ["control", "--tissue", "beef-liver-linear"], "nonlinear-wiechert"),
    ("control-plot-jpg", ["control", "--plot", "c.jpg"], "must end in .png"),
    ("control-rerun-suffix", ["control", "--rerun", "save:c.txt"], "must end in .rrd"),
    ("control-case-unknown", ["control", "--case", "bogus"], "invalid choice"),
    (
        "control-spawn-and-bad-tissue",
        ["control", "--tissue", "pork", "--rerun", "spawn"],
        "unknown tissue",
    ),
    # ---------------------------------------------------------------- sweep
    ("sweep-no-spec", ["sweep"], "required: SPEC.toml"),
    ("sweep-missing-spec", ["sweep", "missing.toml"], "no such file"),
    ("sweep-spec-folder", ["sweep", "folder"], "not a file"),
    ("sweep-not-toml", ["sweep", "h.csv"], "not valid TOML"),
    ("sweep-no-command", ["sweep", "empty.toml"], "name the command"),
    ("sweep-unknown-command", ["sweep", "bogus.toml"], "unknown command 'bogus'"),
    ("sweep-command-without-json", ["sweep", "scene.toml"], "no --json summary"),
    ("sweep-of-sweeps", ["sweep", "nested.toml"], "cannot run sweeps"),
    ("sweep-unknown-option", ["sweep", "unknown-option.toml"], "has no option --bogus"),
    ("sweep-owned-option", ["sweep", "owned.toml"], "set by the sweep"),
    ("sweep-invalid-choice", ["sweep", "choice.toml"], "invalid choice: 'zigzag'"),
    ("sweep-empty-axis", ["sweep", "empty-axis.toml"], "non-empty list"),
    ("sweep-random-no-samples", ["sweep", "no-samples.toml"], "samples"),
    ("sweep-random-units", ["sweep", "units.toml"], "same unit"),
    ("sweep-duplicate-runs", ["sweep", "twice.toml"], "same inputs"),
    ("sweep-population-model", ["sweep", "pop-model.toml"], "unknown model"),
    ("sweep-population-no-curves", ["sweep", "pop-glob.toml"], "matches no file"),
    ("sweep-workers-zero", ["sweep", "ok.toml", "--workers", "0"], "--workers must be >= 1"),
    ("sweep-address-local", ["sweep", "ok.toml", "--address", "auto"], "--address applies"),
    ("sweep-engine-unknown", ["sweep", "ok.toml", "--engine", "dask"], "invalid choice"),
    (
        "sweep-metric-without-report",
        ["sweep", "ok.toml", "--metric", "peak_force_N"],
        "--metric applies to --report",
    ),
    ("sweep-strict-dry-run", ["sweep", "ok.toml", "--dry-run", "--strict"], "no effect"),
    ("sweep-report-and-dry-run", ["sweep", "ok.toml", "--report", "--dry-run"], "contradict"),
    ("sweep-report-no-table", ["sweep", "ok.toml", "--report"], "no table yet"),
    ("sweep-out-dir-file", ["sweep", "ok.toml", "--out-dir", "keep.csv"], "not a folder"),
    ("sweep-out-dir-empty", ["sweep", "ok.toml", "--out-dir", ""], "must not be empty"),
    (
        "sweep-out-dir-missing-parent",
        ["sweep", "ok.toml", "--out-dir", "/nonexistent/x/y"],
        "does not exist",
    ),
    # --------------------------------------------------------------- teleop
    ("teleop-architecture-unknown", ["teleop", "--architecture", "bogus"], "invalid choice"),
    ("teleop-delay-no-unit", ["teleop", "--delay", "50"], "no unit"),
    ("teleop-delay-negative", ["teleop", "--delay", "-5ms"], "--delay must be >= 0"),
    ("teleop-delay-huge", ["teleop", "--delay", "10s"], "--delay must be at most 2 s"),
    ("teleop-jitter-no-unit", ["teleop", "--jitter", "3"], "no unit"),
    ("teleop-loss", ["teleop", "--loss", "1.5"], "--loss must be 0..0.99"),
    ("teleop-force-scale-zero", ["teleop", "--force-scale", "0"], "--force-scale must be"),
    ("teleop-depth-scale-nan", ["teleop", "--depth-scale", "nan"], "--depth-scale must be"),
    ("teleop-force-scale-word", ["teleop", "--force-scale", "ten"], "invalid float"),
    ("teleop-tissue-unknown", ["teleop", "--tissue", "pork"], "unknown tissue 'pork'"),
    ("teleop-unusable", ["teleop", "--tissue", "phase1-E-chicken-liver"], "unusable"),
    ("teleop-target-range", ["teleop", "--target", "6mm"], "use --force"),
    ("teleop-target-thickness", ["teleop", "--target", "30mm", "--force"], "thickness"),
    ("teleop-target-negative", ["teleop", "--target", "-4mm"], "--target must be > 0"),
    ("teleop-target-unit", ["teleop", "--intent", "force", "--target", "4mm"], "not a force"),
    ("teleop-hold-negative", ["teleop", "--hold", "-1s"], "--hold must be >= 0"),
    ("teleop-speed-zero", ["teleop", "--speed", "0mm/s"], "--speed must be > 0"),
    ("teleop-cycles-zero", ["teleop", "--cycles", "0"], "cycles"),
    ("teleop-duration-negative", ["teleop", "--duration", "-1s"], "--duration must be > 0"),
    ("teleop-duration-long", ["teleop", "--duration", "1h"], "at most 600 s"),
    ("teleop-mode-unknown", ["teleop", "--mode", "6dof"], "invalid choice"),
    ("teleop-grid-zero", ["teleop", "--grid", "0"], "grid"),
    ("teleop-grid-lumped", ["teleop", "--slave", "lumped", "--grid", "8"], "no effect"),
    ("teleop-renderer-without-model", ["teleop", "--renderer", "polytopic"], "no effect"),
    (
        "teleop-polytopic-linear",
        [
            "teleop",
            "--architecture",
            "model",
            "--renderer",
            "polytopic",
            "--tissue",
            "beef-liver-linear",
        ],
        "nonlinear-wiechert",
    ),
    (
        "teleop-udp-with-intent",
        ["teleop", "--operator", "udp", "--intent", "force"],
        "no effect with --operator udp",
    ),
    ("teleop-port-without-udp", ["teleop", "--port", "5000"], "only with --operator udp"),
    ("teleop-port-range", ["teleop", "--operator", "udp", "--port", "70000"], "port"),
    (
        "teleop-watchdog-zero",
        ["teleop", "--operator", "udp", "--watchdog", "0ms"],
        "--watchdog must be > 0",
    ),
    ("teleop-bind-bad", ["teleop", "--operator", "udp", "--bind", "999.1.1.1"], "cannot bind"),
    (
        "teleop-study-with-udp",
        ["teleop", "--study", "phase1", "--operator", "udp"],
        "no effect with --study",
    ),
    ("teleop-study-out", ["teleop", "--study", "phase2", "--out", "s.csv"], "no effect"),
    ("teleop-participants-alone", ["teleop", "--participants", "5"], "only with --study"),
    (
        "teleop-participants-zero",
        ["teleop", "--study", "phase1", "--participants", "0"],
        "participants",
    ),
    ("teleop-study-unknown", ["teleop", "--study", "phase3"], "invalid choice"),
    ("teleop-plot-jpg", ["teleop", "--plot", "t.jpg"], "must end in .png"),
    ("teleop-out-folder", ["teleop", "--out", "folder"], "is a folder"),
    ("teleop-rerun-suffix", ["teleop", "--rerun", "save:t.txt"], "must end in .rrd"),
    # -------------------------------------------------------------- tissues
    ("tissues-unknown-option", ["tissues", "--csv"], "unrecognized"),
    # ------------------------------------------------------------ arm, scene
    ("fk-no-unit", ["arm", "fk", "--q", "0,0,0,0,0,0"], "no unit"),
    ("fk-count", ["arm", "fk", "--q", "0rad,0rad,80mm"], "expected 6"),
    ("fk-limits", ["arm", "fk", "--q", "0rad,0rad,300mm,0rad,0rad,0rad"], "outside its limits"),
    (
        "fk-negative-limits",
        ["arm", "fk", "--q", "-10rad,0rad,80mm,0rad,0rad,0rad"],
        "outside its limits",
    ),
    ("fk-dimension", ["arm", "fk", "--q", "0rad,0rad,80deg,0rad,0rad,0rad"], "not a length unit"),
    ("fk-angle-grammar", ["arm", "fk", "--q", "0mm,0rad,80mm,0rad,0rad,0rad"], "not an angle unit"),
    ("fk-missing-q", ["arm", "fk"], "required: --q"),
    ("ik-unreachable", ["arm", "ik", "--tip", "0mm,0mm,-900mm"], "cannot reach"),
    ("ik-count", ["arm", "ik", "--tip", "1mm,2mm"], "expected 3"),
    ("arm-no-op", ["arm"], "required"),
    ("scene-missing-folder", ["scene", "--export", "/nonexistent/dir/s.xml"], "does not exist"),
    (
        "scene-indenter-size",
        ["scene", "--export", "s.xml", "--indenter-size", "0mm"],
        "indenter size",
    ),
    ("scene-folder", ["scene", "--export", "folder"], "is a folder"),
    ("scene-suffix", ["scene", "--export", "s.txt"], "must end in .xml"),
    ("scene-empty", ["scene", "--export", ""], "must not be empty"),
    ("scene-patch-negative", ["scene", "--export", "s.xml", "--patch", "-20mm"], "patch sides"),
]

if PROC:  # unwritable although every permission check passes as root
    BAD += [
        ("out-proc", ["simulate", "--out", "/proc/x.csv"], "cannot create files"),
        ("plot-proc", ["simulate", "--plot", "/proc/x.png"], "cannot create files"),
        ("rerun-proc", ["simulate", "--rerun", "save:/proc/x.rrd"], "cannot create files"),
        ("palpate-plot-proc", ["palpate", *MOCAP, "--plot", "/proc/x.png"], "cannot create"),
        ("fit-plot-proc", ["fit", "--curve", "curve.csv", "--plot", "/proc/f.png"], "cannot"),
        (
            "compare-csv-proc",
            ["compare", *LIVER, "--curve", "curve.csv", "--csv", "/proc/c.csv"],
            "cannot create files",
        ),
        (
            "fit-rerun-proc",
            ["fit", "--curve", "curve.csv", "--rerun", "save:/proc/f.rrd"],
            "cannot create",
        ),
        ("control-plot-proc", ["control", "--plot", "/proc/c.png"], "cannot create files"),
        ("teleop-plot-proc", ["teleop", "--plot", "/proc/t.png"], "cannot create files"),
        ("scene-proc", ["scene", "--export", "/proc/s.xml"], "cannot create files"),
        ("sweep-out-dir-proc", ["sweep", "ok.toml", "--out-dir", "/proc/sweep"], "cannot create"),
        ("scan-trace-proc", ["scan", *SCAN, "--trace", "/proc/t.csv"], "cannot create files"),
    ]


SWEEP = 'command = "simulate"\n'
POPULATION = '[population]\nmodel = "MODEL"\n[population.materials]\nm = ["FILES"]\n'
SPECS = {
    "ok.toml": SWEEP + '[grid]\nrate = ["20mm/min", "100mm/min"]\n',
    "empty.toml": "",
    "bogus.toml": 'command = "bogus"\n',
    "scene.toml": 'command = "scene"\n',
    "nested.toml": 'command = "sweep"\n',
    "unknown-option.toml": SWEEP + "[options]\nbogus = 1\n",
    "owned.toml": SWEEP + '[options]\nout = "x.csv"\n',
    "choice.toml": SWEEP + '[grid]\nprotocol = ["zigzag"]\n',
    "empty-axis.toml": SWEEP + "[grid]\nrate = []\n",
    "no-samples.toml": SWEEP + '[random]\ndepth = {low = "1mm", high = "4mm"}\n',
    "units.toml": SWEEP + '[random]\nsamples = 2\ndepth = {low = "1mm", high = "4"}\n',
    "twice.toml": SWEEP + '[grid]\nrate = ["1mm/s", "1mm/s"]\n',
    "pop-model.toml": POPULATION.replace("MODEL", "burgers").replace("FILES", "curve.csv"),
    "pop-glob.toml": POPULATION.replace("MODEL", "kelvin").replace("FILES", "nothing*.csv"),
}
"""Sweep specs of the sweep rows, written into the working folder."""


def test_the_table_is_large_and_covers_every_command():
    commands = {argv[0] for _, argv, _ in BAD if argv}
    assert len(BAD) >= 60
    assert commands >= {
        "simulate",
        "palpate",
        "scan",
        "fit",
        "compare",
        "control",
        "teleop",
        "tissues",
        "arm",
        "scene",
        "sweep",
    }


@pytest.fixture
def workdir(tmp_path, monkeypatch):
    """A working folder with inputs, an existing output and odd files; no display."""
    work = tmp_path / "work"
    work.mkdir()
    monkeypatch.chdir(work)
    monkeypatch.setenv("TISSUESIM_LIBRARY", str(tmp_path / "library"))
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    (tmp_path / "tmp").mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path / "tmp"))
    (work / "h.csv").write_text("time_s,depth_m\n0,0\n1,2e-3\n3,2e-3\n")
    (work / "deep.csv").write_text("time_s,depth_m\n0,0\n1,30e-3\n")
    (work / "offset.csv").write_text("time_s,depth_m\n0,1e-3\n1,2e-3\n")
    (work / "bad.csv").write_text("time_s,depth_m,force_N\n0,0,0\n1,abc,1\n")
    t = np.linspace(0.0, 2.0, 41)
    curve = "time_s,depth_m,force_N\n" + "".join(
        f"{a},{1e-3 * a},{0.3 * a + 0.01 * a * a}\n" for a in t
    )
    (work / "curve.csv").write_text(curve)
    (work / "deep-curve.csv").write_text("time_s,depth_m,force_N\n0,0,0\n1,3e-3,0.5\n2,6e-3,1.5\n")
    (work / "zero.csv").write_text("time_s,depth_m,force_N\n0,0,0\n1,0.001,0\n")
    (work / "meas.png").write_text(curve)
    (work / "keep.csv").write_text("precious\n")
    (work / "folder").mkdir()
    os.symlink(work / "nowhere", work / "dangling")
    for name, text in SPECS.items():
        (work / name).write_text(text)
    sock = socket.socket(socket.AF_UNIX)
    sock.bind(str(work / "sock"))
    yield tmp_path
    sock.close()


def snapshot(root: Path) -> dict:
    """Every path under ``root``: type, mode, size, mtime and content hash of files.

    Folders are compared by what they hold, not by their mtime: the output check
    creates and deletes a probe file to learn whether files can be created there.
    """
    out = {}
    for p in sorted(root.rglob("*")):
        st = p.lstat()
        entry = (stat.S_IFMT(st.st_mode), stat.S_IMODE(st.st_mode))
        if stat.S_ISREG(st.st_mode):
            entry += (st.st_size, st.st_mtime_ns, hashlib.sha256(p.read_bytes()).hexdigest())
        out[str(p.relative_to(root))] = entry
    return out


@pytest.mark.parametrize(("argv", "message"), [c[1:] for c in BAD], ids=[c[0] for c in BAD])
def test_bad_input_obeys_the_contract(argv, message, workdir, capsys):
    before = snapshot(workdir)
    code = main(argv)
    out, err = capsys.readouterr()
    assert code == 2, err
    assert err.count("\n") == 1 and err.endswith("\n"), err
    assert message in err, err
    assert "Traceback" not in err and out == ""
    assert snapshot(workdir) == before  # nothing created, changed or left behind


@pytest.mark.parametrize(
    "argv",
    [
        ["simulate", "--tissue", "beef-liver-nonlinear", "--param", "kappa0=1e6/m"],
        ["arm", "fk", "--q", "-10rad,0rad,80mm,0rad,0rad,0rad"],
    ],
    ids=["overflow-mid-run", "negative-joint"],
)
def test_the_console_script_prints_one_line_and_no_traceback(argv, tmp_path):
    proc = subprocess.run(
        [sys.executable, "-m", "tissuesim", *argv], capture_output=True, text=True, cwd=tmp_path
    )
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    assert proc.stderr.count("\n") == 1, proc.stderr  # no RuntimeWarning either
    assert list(tmp_path.iterdir()) == []  # the default folder made for the run is gone


def test_a_default_output_folder_that_is_a_file_is_refused(workdir, capsys):
    (workdir / "work" / "tissuesim-out").write_text("not a folder\n")
    before = snapshot(workdir)
    assert main(["simulate"]) == 2
    err = capsys.readouterr().err
    assert "is not a folder" in err and err.count("\n") == 1
    assert snapshot(workdir) == before


# ----------------------------------------------------------------- special files
def _device(path: Path, minor: int) -> Path:
    """A character device like /dev/null (minor 3) or /dev/full (minor 7) at ``path``."""
    try:
        os.mknod(path, stat.S_IFCHR | 0o666, os.makedev(1, minor))
    except PermissionError:
        pytest.skip("creating a character device needs CAP_MKNOD")
    return path


TINY = ["--hold", "1s", "--dt", "10ms"]


def test_writing_to_a_character_device_leaves_it_a_device(workdir, capsys):
    dev = _device(workdir / "work" / "null", 3)
    argv = ["simulate", *TINY, "--out", str(dev), "--plot", str(dev), "--rerun", f"save:{dev}"]
    assert main(argv) == 0
    assert main(["scene", "--export", str(dev)]) == 0
    assert stat.S_ISCHR(dev.lstat().st_mode)
    assert sorted(p.name for p in (workdir / "work").iterdir() if p.name.startswith(".")) == []
    assert list((workdir / "tmp").iterdir()) == []  # temporaries of device outputs removed


def test_writing_to_a_fifo_streams_into_it(workdir, capsys):
    fifo = workdir / "work" / "pipe"
    os.mkfifo(fifo)
    received = []
    reader = threading.Thread(target=lambda: received.append(fifo.read_bytes()))
    reader.start()
    assert main(["simulate", *TINY, "--out", str(fifo), "--no-plot"]) == 0
    reader.join(timeout=30)
    assert stat.S_ISFIFO(fifo.lstat().st_mode)
    lines = received[0].decode().splitlines()
    assert lines[0] == "time_s,depth_m,force_N" and len(lines) == 1 + 341  # 3.4 s at 10 ms


def test_a_full_device_is_an_error_and_nothing_else_is_written(workdir, capsys):
    full = _device(workdir / "work" / "full", 7)
    before = snapshot(workdir)
    assert main(["simulate", *TINY, "--out", str(full), "--plot", "p.png"]) == 2
    err = capsys.readouterr().err
    assert "No space left on device" in err and err.count("\n") == 1
    assert snapshot(workdir) == before  # the plot was not moved into place either


def test_a_failed_write_to_a_regular_file_is_an_error(tmp_path):
    """The file-size limit makes writes fail (EFBIG) like a full disk: exit 2, no file."""

    def limit():
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        resource.setrlimit(resource.RLIMIT_FSIZE, (20_000, 20_000))

    argv = ["simulate", "--hold", "5s", "--out", "big.csv", "--no-plot"]
    proc = subprocess.run(
        [sys.executable, "-m", "tissuesim", *argv],
        capture_output=True,
        text=True,
        cwd=tmp_path,
        preexec_fn=limit,
    )
    assert proc.returncode == 2, proc.stderr
    assert "File too large" in proc.stderr and proc.stderr.count("\n") == 1, proc.stderr
    assert list(tmp_path.iterdir()) == []  # 7.4k rows did not fit in 20 kB: nothing left


def test_a_symlinked_output_replaces_its_target_and_keeps_the_link(workdir, capsys):
    work = workdir / "work"
    os.symlink(work / "keep.csv", work / "link.csv")
    assert main(["simulate", *TINY, "--out", "link.csv", "--no-plot"]) == 0
    assert (work / "link.csv").is_symlink()
    assert (work / "keep.csv").read_text().startswith("time_s,depth_m,force_N")


# ------------------------------------------------------------------- signals
@pytest.mark.parametrize(("sig", "code"), [(signal.SIGTERM, 143), (signal.SIGINT, 130)])
def test_a_signal_leaves_no_temporary_and_no_output(sig, code, tmp_path):
    """Killed while streaming its recording: no hidden .rrd, no outputs, no empty
    default folder."""
    argv = ["palpate", "--arm", "mocap", "--grid", "2", "--hold", "100s"]
    proc = subprocess.Popen(
        [sys.executable, "-m", "tissuesim", *argv], cwd=tmp_path, stderr=subprocess.PIPE, text=True
    )
    folder = tmp_path / "tissuesim-out"

    deadline = time.monotonic() + 120
    while not (folder.is_dir() and any(folder.iterdir())) and proc.poll() is None:
        assert time.monotonic() < deadline, "the run never started its recording"
        time.sleep(0.02)
    temporaries = [p.name for p in folder.iterdir()]
    proc.send_signal(sig)
    err = proc.communicate(timeout=60)[1]
    assert temporaries and all(name.startswith(".palpate.rrd.") for name in temporaries)
    assert proc.returncode == code and err.count("\n") == 1, err
    assert list(tmp_path.iterdir()) == []


# --------------------------------------------------------------- valid runs
def test_relying_on_the_default_recording_creates_the_default_folder(workdir, capsys):
    work = workdir / "work"
    argv = [
        "palpate",
        "--arm",
        "mocap",
        "--grid",
        "2",
        "--hold",
        "0.1s",
        "--out",
        "a.csv",
        "--plot",
        "a.png",
    ]
    assert main(argv) == 0
    assert (work / "a.csv").is_file() and (work / "a.png").is_file()
    assert (work / "tissuesim-out" / "palpate.rrd").stat().st_size > 0
    assert sorted(p.name for p in (work / "tissuesim-out").iterdir()) == ["palpate.rrd"]


def test_spawn_without_a_display_saves_and_says_so_once(workdir, capsys):
    """fit and control with --rerun spawn and no display: one stderr line, exit 0, the
    recording in the default file; control's JSON delay margin is explicit bounds."""
    work = workdir / "work"
    assert main(["fit", "--model", "kelvin", "--curve", "curve.csv", "--rerun", "spawn"]) == 0
    err = capsys.readouterr().err  # said once, beside the fit's own warnings (undetermined)
    said = [line for line in err.splitlines() if "rerun" in line]
    assert len(said) == 1 and "no display" in said[0], err
    assert all("rerun" in line or "undetermined" in line for line in err.splitlines()), err
    assert (work / "tissuesim-out" / "fit.rrd").stat().st_size > 0
    assert main(["control", "--case", "nominal", "--rerun", "spawn", "--json"]) == 0
    out, err = capsys.readouterr()
    assert err.count("\n") == 1 and "no display" in err, err
    assert (work / "tissuesim-out" / "control.rrd").stat().st_size > 0
    margin = json.loads(out)["delay_margin_ms"]
    assert None not in margin.values() and margin["searched_up_to"] == 200
    assert margin["lower_bound"] <= margin.get("upper_bound", margin["searched_up_to"])


def test_negative_joint_values_reach_the_parser(capsys):
    assert main(["arm", "fk", "--q", "-1.4rad,-5deg,80mm,0deg,-10deg,0rad"]) == 0
    q = json.loads(capsys.readouterr().out)["q"]
    assert q[0] == pytest.approx(-1.4) and q[1] == pytest.approx(np.radians(-5))


def test_version_is_the_projects(capsys):
    import tomllib

    meta = tomllib.loads((Path(__file__).parents[1] / "pyproject.toml").read_text())
    assert main(["--version"]) == 0
    assert capsys.readouterr().out.strip() == f"tissuesim {meta['project']['version']}"


def _options(parser):
    for action in parser._actions:
        if hasattr(action, "choices") and isinstance(action.choices, dict):  # subcommands
            for name, sub in action.choices.items():
                yield from ((f"{name} {n}", a) for n, a in _options(sub))
        elif action.option_strings and action.dest not in ("help", "version"):
            yield action.option_strings[0], action


def test_every_option_has_help_that_states_its_default():
    options = list(_options(build_parser()))
    assert len(options) >= 60
    missing = [name for name, a in options if not a.help or not (a.required or "default" in a.help)]
    assert missing == []


def test_tissues_json_carries_units_and_the_measured_range(capsys):
    assert main(["tissues", "--json"]) == 0
    listed = {e["name"]: e for e in json.loads(capsys.readouterr().out)}
    assert all(set(e["param_units"]) == set(e["params"]) for e in listed.values())
    assert listed["beef-liver-nonlinear"]["param_units"] == {
        "k0": "N/m",
        "k1": "N/m",
        "k2": "N/m",
        "b1": "Ns/m",
        "b2": "Ns/m",
        "kappa0": "1/m",
        "kappa1": "1/m",
        "kappa2": "1/m",
    }
    assert listed["beef-liver-nonlinear-specific"]["param_units"]["k0"] == "N/m/m^2"
    rng = listed["beef-liver-nonlinear"]["validity"]
    assert rng["depth_m"] == 0.004 and rng["rate_m_s"] == pytest.approx([20e-3 / 60, 750e-3 / 60])


def test_force_runs_outside_the_range_with_one_warning(workdir, capsys):
    argv = ["simulate", "--depth", "6mm", "--force", "--json", "--no-plot", "--out", "x.csv"]
    assert main(argv) == 0
    out, err = capsys.readouterr()
    assert err.count("\n") == 1 and "warning" in err and "--force" in err
    summary = json.loads(out)
    assert summary["outside_measured_range"] == ["depth 6 mm is beyond the 4 mm measured"]
    assert summary["peak_force_N"] > 1.0  # deeper than the 4 mm default: stiffer


# ------------------------------------------------------------ fit --save-tissue
def _stiff_curve(path: Path) -> None:
    """A stiff specimen's constant-rate ramp: Kelvin-Voigt k = 75 kN/m, b = 1 kN s/m,
    to 20 mm at 10 mm/min (1500 N at the end, like a 50 mm Ecoflex cylinder)."""
    t = np.linspace(0.0, 120.0, 121)
    v = 20e-3 / 120.0
    x = v * t
    f = 75e3 * x + 1e3 * v
    f[0] = 0.0
    rows = "".join(f"{a:.17g},{b:.17g},{c:.17g}\n" for a, b, c in zip(t, x, f, strict=True))
    path.write_text("time_s,depth_m,force_N\n" + rows)


def test_save_tissue_says_when_the_fit_is_implausible_and_scales_with_the_face(workdir, capsys):
    _stiff_curve(workdir / "work" / "stiff.csv")
    base = ["fit", "--model", "kelvin-voigt", "--curve", "stiff.csv", "--json"]
    assert main([*base, "--save-tissue", "stiff-unknown-face"]) == 0
    out, err = capsys.readouterr()
    saved = json.loads(out)["saved_tissue"]
    assert saved["usable"] is False and err.count("\n") == 1
    assert "outside 0.0001..1000 N" in err and "--area" in err  # why, and what to do
    assert main([*base, "--area", "1963.5mm2", "--save-tissue", "stiff-cylinder"]) == 0
    out, err = capsys.readouterr()
    saved = json.loads(out)["saved_tissue"]
    assert saved["usable"] is True and err == ""
    assert "within 0.0004909..4909 N" in saved["status"]  # 1963.5 / 400 times the liver's
    entry = json.loads(Path(saved["file"]).read_text())
    assert entry["specimen_area_m2"] == pytest.approx(1963.5e-6)
    assert entry["validity"]["depth_m"] == pytest.approx(20e-3)
    assert entry["validity"]["hold_s"] == 0.0
    # the saved entry runs inside its range and refuses a hold it never saw
    ramp = [
        "simulate",
        "--tissue",
        "stiff-cylinder",
        "--protocol",
        "ramp",
        "--depth",
        "10mm",
        "--rate",
        "10mm/min",
        "--dt",
        "100ms",
        "--no-plot",
        "--out",
        "s.csv",
    ]
    assert main(ramp) == 0
    capsys.readouterr()
    assert main(["simulate", "--tissue", "stiff-cylinder", "--no-plot"]) == 2
    assert "hold 60 s is longer than the 0 s measured" in capsys.readouterr().err
