"""The original slice interpolation: orthogonal projection onto both slices (facts §5).

References
----------
Filip et al., "BRDF slices: Accurate adaptive anisotropic appearance acquisition", CVPR 2013
([7] in the paper); the method as this project defines it is facts §5.

With u = φi − φv and s = φi + φv the axial slice is the line u = −α and the diagonal slice the
line s = 2π + β (mod 2π).  P is projected orthogonally onto the nearest copy of each line, each
slice is read there by linear interpolation along the slice, and the two readings are blended
by inverse distance: P = v_axial · d_diag / (d_axial + d_diag) + v_diag · d_axial / (…).
Tie rule: a point halfway between two copies of a line takes the mean of both feet.
With further slice families (e.g. the retro-reflection slice) every slice is read at its
projection and the readings are blended by inverse distance (weights ∝ 1/d), which is the
formula above for two slices.
"""

from .operator import blend_many, project

NAME = "linear"
PARAMETERS = {}
ELEVATION_DEPENDENT = False  # the projection lives in the azimuthal plane only


def subspace_rows(geom, az):
    """Rows (idx, w) of one subspace with two or more slices (θi, θv > 0) at azimuths ``az``."""
    return blend_many([project(line, az.phi_i, az.phi_v) for line in geom.slices])
