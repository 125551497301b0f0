"""The paper's combination: stencils where the elevations differ enough, linear elsewhere.

References
----------
Vávra & Filip, "BRDF Interpolation using Anisotropic Stencils", section "Test Dataset" and
Fig. 7c: the stencils degenerate near θi = θv, where the original method is used instead.

``min_delta_theta`` (degrees) is the switch: subspaces with |θi − θv| ≥ min_delta_theta use
the stencil.  Its default, 45°, is measured by ``benchmarks/tune_hybrid.py``: the best mean raw
PSNR over the tuning materials and over the demo materials alike (docs/accuracy.md).
"""

import numpy as np

from . import linear, stencil

NAME = "hybrid"
PARAMETERS = {"min_delta_theta": (45.0, "use stencils where |θi − θv| ≥ this (degrees)")}


def choose(geom, min_delta_theta=PARAMETERS["min_delta_theta"][0]):
    """The method for one subspace: stencil where |θi − θv| ≥ min_delta_theta."""
    return stencil if abs(np.degrees(geom.theta_i - geom.theta_v)) >= min_delta_theta - 1e-9 else linear
