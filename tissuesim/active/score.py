"""A map estimate scored against a phantom's truth, on the estimate's evaluation grid.

Per run (every area in [m^2], distance in [m]):

- ``sensitivity``: true-inclusion points called inclusion over true-inclusion points
  (None on a phantom without one); ``specificity``: healthy points called healthy over
  healthy points;
- ``iou``: points in both over points in either (1 when both are empty);
  ``symmetric_difference_m2``: the area in one but not the other;
- ``area_error``: (estimated - true inclusion area) / true area (None without one);
- ``localisation_error_m``: per true inclusion, the distance from its nominal centroid to
  the centroid of the estimated inclusion overlapping it most (the nearest, when none
  overlaps), the mean over inclusions (None when nothing was estimated or nothing is
  true); ``missed``: true inclusions no estimated one overlaps;
- ``false_inclusions``: estimated inclusions that overlap no true one.

These score the best estimate (``est.mask``: the fitted outlines). The margin region
(``est.margin``: the points an inclusion may reach with probability at least
:data:`~tissuesim.active.estimate.MARGIN_PROBABILITY`, the best estimate without a fit)
is scored as a region a resection would take:

- ``margin_sensitivity``, ``margin_specificity``: as above, of the margin region;
- ``margin_iou``: its points in the truth too over points in either;
- ``margin_area_m2``: its area (the estimate's ``estimated_area_m2``, and the truth's
  ``true_area_m2``, for scale);
- ``margin_clear``: every true-inclusion point lies in it (None without an inclusion;
  its mean over runs: the fraction of runs whose margin left no inclusion out).
"""

import math

import numpy as np

from tissuesim.active.estimate import EVAL_SPACING, MapEstimate
from tissuesim.active.phantoms import Phantom

PATCH = (20e-3, 20e-3)
"""[m] the benchmark's patch (the scan's default)."""


def confusion(truth: np.ndarray, guess: np.ndarray) -> dict:
    """Sensitivity, specificity and IoU of the points ``guess`` against ``truth`` (module
    doc), and the points in one but not the other."""
    tp, fp = int((truth & guess).sum()), int((~truth & guess).sum())
    fn, tn = int((truth & ~guess).sum()), int((~truth & ~guess).sum())
    union = tp + fp + fn
    return {
        "sensitivity": tp / (tp + fn) if tp + fn else None,
        "specificity": tn / (tn + fp) if tn + fp else None,
        "iou": tp / union if union else 1.0,
        "mismatch": fp + fn,
    }


def score(est: MapEstimate, phantom: Phantom) -> dict:
    """The scores of ``est`` on ``phantom`` (module doc)."""
    truth = phantom.truth_mask(est.xy, PATCH)
    guess = est.mask
    cell = EVAL_SPACING**2
    region = est.margin
    best, margin = confusion(truth, guess), confusion(truth, region)
    out = {
        "found": est.found,
        "sensitivity": best["sensitivity"],
        "specificity": best["specificity"],
        "iou": best["iou"],
        "symmetric_difference_m2": best["mismatch"] * cell,
        "estimated_area_m2": float(guess.sum() * cell),
        "true_area_m2": float(truth.sum() * cell),
        "area_error": float((guess.sum() - truth.sum()) / truth.sum()) if truth.any() else None,
        "peak_contrast": est.peak_contrast,
        "boundary_uncertainty_m2": est.boundary_uncertainty,
        "estimated_inclusions": len(est.components),
        "margin_sensitivity": margin["sensitivity"],
        "margin_specificity": margin["specificity"],
        "margin_iou": margin["iou"],
        "margin_area_m2": float(region.sum() * cell),
        "margin_clear": bool(region[truth].all()) if truth.any() else None,
    }
    regions = phantom.truth(PATCH)
    masks = [r["region"].weight(est.xy, PATCH) >= 0.5 for r in regions]
    comp_masks = [c["mask"] for c in est.components]
    errors, missed = [], 0
    for r, m in zip(regions, masks, strict=True):
        if not est.components:
            missed += 1
            continue
        overlap = [int((m & cm).sum()) for cm in comp_masks]
        if max(overlap) == 0:
            missed += 1
            j = int(np.argmin([math.dist(r["centre_m"], c["centre_m"]) for c in est.components]))
        else:
            j = int(np.argmax(overlap))
        errors.append(math.dist(r["centre_m"], est.components[j]["centre_m"]))
    out["localisation_error_m"] = float(np.mean(errors)) if errors else None
    out["missed"] = missed
    out["false_inclusions"] = sum(1 for cm in comp_masks if not any((cm & m).any() for m in masks))
    return out
