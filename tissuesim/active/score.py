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
"""

import math

import numpy as np

from tissuesim.active.estimate import EVAL_SPACING, MapEstimate
from tissuesim.active.phantoms import Phantom

PATCH = (20e-3, 20e-3)
"""[m] the benchmark's patch (the scan's default)."""


def score(est: MapEstimate, phantom: Phantom) -> dict:
    """The scores of ``est`` on ``phantom`` (module doc)."""
    truth = phantom.truth_mask(est.xy, PATCH)
    guess = est.mask
    cell = EVAL_SPACING**2
    tp, fp = int((truth & guess).sum()), int((~truth & guess).sum())
    fn, tn = int((truth & ~guess).sum()), int((~truth & ~guess).sum())
    union = tp + fp + fn
    out = {
        "found": est.found,
        "sensitivity": tp / (tp + fn) if tp + fn else None,
        "specificity": tn / (tn + fp) if tn + fp else None,
        "iou": tp / union if union else 1.0,
        "symmetric_difference_m2": (fp + fn) * cell,
        "estimated_area_m2": float(guess.sum() * cell),
        "true_area_m2": float(truth.sum() * cell),
        "area_error": float((guess.sum() - truth.sum()) / truth.sum()) if truth.any() else None,
        "peak_contrast": est.peak_contrast,
        "boundary_uncertainty_m2": est.boundary_uncertainty,
        "estimated_inclusions": len(est.components),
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
