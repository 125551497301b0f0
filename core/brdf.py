"""Tabulated anisotropic BRDFs on a regular elevation/azimuth grid.

Conventions (facts §2, paper eq. 2): directions point away from the surface, in the local
frame with x along the tangent (the material's reference direction), z along the normal:
x = sin θ cos φ, y = sin θ sin φ, z = cos θ.  Angles are stored in degrees (exact for the
UTIA grid) and converted to radians for the numerics.

Values are indexed ``[θi, φi, θv, φv, channel]``.
"""

from dataclasses import dataclass, field

import numpy as np

from .errors import BRDFSlicesError

__all__ = ["Grid", "TabulatedBRDF", "UTIA_GRID", "to_cartesian", "to_spherical"]


def _regular(values, name):
    values = np.asarray(values, dtype=np.float64)
    if values.ndim != 1 or values.size < 1:
        raise BRDFSlicesError(f"{name} axis must be a non-empty 1-D array")
    if not np.all(np.isfinite(values)):
        raise BRDFSlicesError(f"{name} axis holds non-finite angles")
    if values.size > 1:
        steps = np.diff(values)
        if np.any(steps <= 0) or np.ptp(steps) > 1e-9 * max(1.0, abs(steps[0])):
            raise BRDFSlicesError(f"{name} axis is not a regular increasing grid")
    return values


@dataclass(frozen=True, eq=False)
class Grid:
    """A regular grid: elevations ``theta`` (degrees, within [0, 90)) and azimuths ``phi``
    (degrees, starting at 0 and covering the full circle with a constant step)."""

    theta: np.ndarray
    phi: np.ndarray

    def __post_init__(self):
        theta = _regular(self.theta, "theta")
        phi = _regular(self.phi, "phi")
        if theta[0] < 0 or theta[-1] >= 90:
            raise BRDFSlicesError("theta axis must lie within [0°, 90°)")
        if abs(phi[0]) > 1e-12:
            raise BRDFSlicesError("phi axis must start at 0°")
        step = 360.0 / phi.size
        if abs(phi[-1] + step - 360.0) > 1e-9 * 360:
            raise BRDFSlicesError("phi axis must cover 360° with a constant step (no repeated 360°)")
        theta.setflags(write=False)
        phi.setflags(write=False)
        object.__setattr__(self, "theta", theta)
        object.__setattr__(self, "phi", phi)

    @classmethod
    def regular(cls, theta_step=15.0, phi_step=7.5, theta_max=75.0):
        """Grid with θ = 0, step, ..., theta_max and φ = 0, step, ..., 360 − step (degrees)."""
        n_theta = int(round(theta_max / theta_step)) + 1
        n_phi = int(round(360.0 / phi_step))
        return cls(np.arange(n_theta) * float(theta_step), np.arange(n_phi) * (360.0 / n_phi))

    @property
    def shape(self):
        """Shape of a table on this grid, without the channel axis."""
        return (self.theta.size, self.phi.size, self.theta.size, self.phi.size)

    @property
    def phi_step(self):
        return 360.0 / self.phi.size

    @property
    def theta_rad(self):
        return np.radians(self.theta)

    @property
    def phi_rad(self):
        return np.radians(self.phi)

    def key(self):
        """Hashable identity of the grid (used to cache reconstruction operators)."""
        return (self.theta.tobytes(), self.phi.size)

    def __eq__(self, other):
        return isinstance(other, Grid) and self.key() == other.key()

    def __hash__(self):
        return hash(self.key())

    def __repr__(self):
        return (f"Grid(theta={self.theta[0]:g}..{self.theta[-1]:g}° ({self.theta.size}), "
                f"phi step {self.phi_step:g}° ({self.phi.size}))")


UTIA_GRID = Grid.regular(15.0, 7.5, 75.0)
"""The UTIA database grid (facts §6): θ = 0..75° step 15°, φ = 0..352.5° step 7.5°."""


@dataclass(eq=False)
class TabulatedBRDF:
    """An anisotropic BRDF tabulated on ``grid``: ``values[θi, φi, θv, φv, channel]``.

    ``name`` is for people (file stem or model name); ``channels`` names the last axis;
    ``units`` is free text (e.g. ``"1/sr"`` or ``"relative"``).
    """

    grid: Grid
    values: np.ndarray
    channels: tuple = ("R", "G", "B")
    name: str = "brdf"
    units: str = "1/sr"
    metadata: dict = field(default_factory=dict)

    def __post_init__(self):
        values = np.asarray(self.values)
        if values.dtype.kind != "f":
            values = values.astype(np.float64)
        self.channels = tuple(str(c) for c in self.channels)
        expected = self.grid.shape + (len(self.channels),)
        if values.shape != expected:
            raise BRDFSlicesError(f"BRDF values have shape {values.shape}, expected {expected}")
        self.values = values

    @property
    def n_channels(self):
        return len(self.channels)

    def subspace(self, i_theta_i, i_theta_v):
        """The (φi, φv, channel) torus of one elevation pair (a view, not a copy)."""
        return self.values[i_theta_i, :, i_theta_v, :, :]


def to_cartesian(theta, phi):
    """Unit vectors (..., 3) from elevation and azimuth in radians (paper eq. 2)."""
    theta, phi = np.broadcast_arrays(np.asarray(theta, dtype=np.float64), np.asarray(phi, dtype=np.float64))
    s = np.sin(theta)
    return np.stack([s * np.cos(phi), s * np.sin(phi), np.cos(theta)], axis=-1)


def to_spherical(xyz):
    """Elevation and azimuth (radians, azimuth in [0, 2π)) of vectors (..., 3) (paper eq. 2).

    The azimuth uses atan2, not the printed arctan(y/x), so it is right in every quadrant.
    """
    xyz = np.asarray(xyz, dtype=np.float64)
    norm = np.linalg.norm(xyz, axis=-1)
    theta = np.arccos(np.clip(xyz[..., 2] / np.where(norm > 0, norm, 1.0), -1.0, 1.0))
    phi = np.mod(np.arctan2(xyz[..., 1], xyz[..., 0]), 2 * np.pi)
    return theta, phi
