"""tools/reference/fit_label_anchors.py: the heuristic's constants fitted to label errors.

Synthetic labels whose corner errors are Laplace with a known b(iou) = 0.3 exp(-1.5 iou) + 0.05:
the maximum-likelihood fit must give back b at IoU 0, 0.5 and 1 within 3%. With 20,000 labels of 8
coordinates each, a Laplace scale estimated from n samples has a relative standard error of
1 / sqrt(n); the three constants share the samples, so each anchor rests on some 50,000 of them
(0.45%), and 3% is over six standard errors, while fitting squared errors (a Gaussian) or the
wrong IoU would miss by tens of percent. And the corner pairing: a label listed from another
corner (turned by 90 degrees, length and width swapped) has the same errors as its own listing.
"""

import math

import numpy as np

from fit_label_anchors import corner_errors, fit, scale


def test_the_fit_recovers_known_constants():
    rng = np.random.default_rng(17)
    ious = rng.uniform(0, 1, 20000)
    truth = 0.3 * np.exp(-1.5 * ious) + 0.05
    errors = np.abs(rng.laplace(0, truth[:, None], (len(ious), 8)))
    constants = fit(ious, errors)
    for iou in (0.0, 0.5, 1.0):
        expected = 0.3 * math.exp(-1.5 * iou) + 0.05
        assert abs(scale(constants, iou) / expected - 1) < 0.03, (iou, constants)


def test_corner_errors_pair_the_closest_listing():
    truth = {"center": [10.0, 2.0], "heading": 0.3, "length": 4.0, "width": 2.0}
    shifted = dict(truth, center=[10.1, 2.0])
    assert np.allclose(corner_errors(shifted, truth), [0.1, 0.0] * 4)
    turned = dict(shifted, heading=0.3 + math.pi / 2, length=2.0, width=4.0)
    assert np.allclose(corner_errors(turned, truth), [0.1, 0.0] * 4)
