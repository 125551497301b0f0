"""Slice measurements: the data a slice gantry records (paper eq. 1, facts §3).

For each measured elevation pair (θi, θv) the device records an *axial* slice
(φi = φv − α: light and camera rotate together) and a *diagonal* slice
(φi = 2π − φv + β: they rotate in opposite directions).  Every sample is stored with its
view azimuth φv; the light azimuth follows from the slice kind, α and β.  Where θi = 0 or
θv = 0 one slice determines the whole subspace and one slice is enough.

A device may record further *slice families* (:class:`SliceFamily`), each a line of the
(φi, φv) torus of one of the two types: axial-type, u = φi − φv = −offset (the
retro-reflection slice φi = φv is axial-type with offset 0), or diagonal-type,
w = φi + φv = 2π + offset.  The classic families are ``axial`` (offset α) and ``diagonal``
(offset β); a slice of another family carries its :class:`SliceFamily`.

A measurement also names the grid the full BRDF is reconstructed on.
"""

from dataclasses import dataclass, field

import numpy as np

from .brdf import Grid
from .errors import BRDFSlicesError

__all__ = ["Slice", "SliceMeasurement", "SliceFamily", "AXIAL", "DIAGONAL", "RETRO", "slice_phi_i"]

AXIAL = "axial"
DIAGONAL = "diagonal"
KINDS = (AXIAL, DIAGONAL)
TYPES = KINDS


@dataclass(frozen=True)
class SliceFamily:
    """A family of slices: one line of each (φi, φv) subspace torus (generalised eq. 1).

    ``type`` ``axial``: φi = φv − offset (light and camera rotate together);
    ``diagonal``: φi = 2π − φv + offset (they rotate in opposite directions).  ``offset`` in
    degrees.  ``name`` identifies the family in a measurement (one word); ``axial`` and
    ``diagonal`` are reserved for the classic families with offsets α and β.
    """

    name: str
    type: str
    offset: float

    def __post_init__(self):
        name = str(self.name)
        if not name or name.split() != [name] or name.startswith("#"):
            raise BRDFSlicesError(f"slice family name {self.name!r} must be one word")
        if self.type not in TYPES:
            raise BRDFSlicesError(f"slice family {name!r}: unknown type {self.type!r} (expected 'axial' or 'diagonal')")
        offset = float(self.offset)
        if not np.isfinite(offset):
            raise BRDFSlicesError(f"slice family {name!r}: offset must be a finite angle")
        object.__setattr__(self, "name", name)
        object.__setattr__(self, "offset", offset)

    def phi_i(self, phi_v):
        """Light azimuth (degrees, in [0, 360)) at view azimuths ``phi_v``."""
        phi_v = np.asarray(phi_v, dtype=np.float64)
        if self.type == AXIAL:
            return np.mod(phi_v - self.offset, 360.0)
        return np.mod(360.0 - phi_v + self.offset, 360.0)

    def text(self):
        """``NAME TYPE OFFSET`` (offset as a round-trip decimal), as files store it."""
        return f"{self.name} {self.type} {self.offset!r}"

    @classmethod
    def parse(cls, text):
        parts = str(text).split()
        if len(parts) != 3:
            raise BRDFSlicesError(f"slice family {text!r} is not 'NAME TYPE OFFSET'")
        try:
            offset = float(parts[2])
        except ValueError:
            raise BRDFSlicesError(f"slice family {text!r}: offset {parts[2]!r} is not a number") from None
        return cls(parts[0], parts[1], offset)


RETRO = SliceFamily("retro", AXIAL, 0.0)
"""The retro-reflection slice φi = φv (ωi = ωv where θi = θv): axial-type, α = 0."""


def classic_families(alpha, beta):
    return (SliceFamily(AXIAL, AXIAL, alpha), SliceFamily(DIAGONAL, DIAGONAL, beta))


def slice_phi_i(kind, phi_v, alpha, beta):
    """Light azimuth (degrees, in [0, 360)) of slice samples at view azimuths ``phi_v`` (eq. 1);
    ``kind`` is ``axial``, ``diagonal`` or a :class:`SliceFamily` (α, β then unused)."""
    if isinstance(kind, SliceFamily):
        return kind.phi_i(phi_v)
    if kind in KINDS:
        return classic_families(alpha, beta)[KINDS.index(kind)].phi_i(phi_v)
    raise BRDFSlicesError(f"unknown slice kind {kind!r} (expected 'axial', 'diagonal' or a SliceFamily)")


@dataclass(eq=False)
class Slice:
    """One measured slice: ``values[k, channel]`` at view azimuths ``phi_v[k]`` (degrees).

    ``kind`` is ``axial``, ``diagonal`` or a :class:`SliceFamily` (then ``kind`` becomes its
    name and ``family`` holds it; ``family`` is None for the classic kinds).  ``phi_v`` is
    normalised to [0, 360) and sorted; samples must be distinct.
    """

    kind: str
    theta_i: float
    theta_v: float
    phi_v: np.ndarray
    values: np.ndarray
    family: SliceFamily = None

    def __post_init__(self):
        if isinstance(self.kind, SliceFamily):
            self.family, self.kind = self.kind, self.kind.name
        if self.family is not None and (self.family.name in KINDS or self.family.name != self.kind):
            raise BRDFSlicesError(f"slice family {self.family.name!r}: the names 'axial' and 'diagonal' are the "
                                  "classic families (offsets α and β); give those as the plain kind")
        if self.family is None and self.kind not in KINDS:
            raise BRDFSlicesError(f"unknown slice kind {self.kind!r} (expected 'axial', 'diagonal' or a SliceFamily)")
        self.theta_i = float(self.theta_i)
        self.theta_v = float(self.theta_v)
        for name, t in (("theta_i", self.theta_i), ("theta_v", self.theta_v)):
            if not (0.0 <= t < 90.0):
                raise BRDFSlicesError(f"{self.kind} slice {name} = {t}° is outside [0°, 90°)")
        phi = np.asarray(self.phi_v, dtype=np.float64).ravel()
        if not np.all(np.isfinite(phi)):
            raise BRDFSlicesError(f"{self.kind} slice ({self.theta_i:g}°, {self.theta_v:g}°) has non-finite azimuths")
        phi = np.mod(phi, 360.0)
        values = np.asarray(self.values, dtype=np.float64)
        if values.ndim == 1:
            values = values[:, None]
        if values.ndim != 2 or values.shape[0] != phi.size:
            raise BRDFSlicesError(
                f"{self.kind} slice ({self.theta_i:g}°, {self.theta_v:g}°): {phi.size} azimuths "
                f"but values of shape {values.shape}")
        if phi.size < 1:
            raise BRDFSlicesError(f"{self.kind} slice ({self.theta_i:g}°, {self.theta_v:g}°) has no samples")
        order = np.argsort(phi, kind="stable")
        phi, values = phi[order], values[order]
        if phi.size > 1 and np.min(np.diff(np.append(phi, phi[0] + 360.0))) < 1e-9:
            raise BRDFSlicesError(
                f"{self.kind} slice ({self.theta_i:g}°, {self.theta_v:g}°) has repeated azimuths")
        self.phi_v, self.values = phi, values

    @property
    def pair(self):
        return (self.theta_i, self.theta_v)

    @property
    def type(self):
        """``axial`` or ``diagonal``: the line type of the slice's family."""
        return self.kind if self.family is None else self.family.type

    def phi_i(self, alpha, beta):
        return slice_phi_i(self.kind if self.family is None else self.family, self.phi_v, alpha, beta)

    def key(self):
        family = None if self.family is None else (self.family.type, self.family.offset)
        return (self.kind, family, self.theta_i, self.theta_v, self.phi_v.tobytes())


@dataclass(eq=False)
class SliceMeasurement:
    """All slices of one measured material.

    ``alpha``/``beta`` are the initial azimuth differences of eq. 1 in degrees; ``grid`` is
    the grid the full BRDF is reconstructed on; ``channels`` names the value columns;
    ``units`` is free text.  At most one slice of each family per elevation pair; slices of
    one family name share one :class:`SliceFamily`.
    """

    alpha: float
    beta: float
    slices: list
    grid: Grid
    channels: tuple = ("R", "G", "B")
    units: str = "1/sr"
    name: str = "measurement"
    metadata: dict = field(default_factory=dict)

    def __post_init__(self):
        self.alpha = float(self.alpha)
        self.beta = float(self.beta)
        if not (np.isfinite(self.alpha) and np.isfinite(self.beta)):
            raise BRDFSlicesError("alpha and beta must be finite angles")
        self.channels = tuple(str(c) for c in self.channels)
        if not self.slices:
            raise BRDFSlicesError("the measurement holds no slices")
        seen = set()
        families = {}
        for s in self.slices:
            if s.family is not None and families.setdefault(s.kind, s.family) != s.family:
                raise BRDFSlicesError(f"slice family {s.kind!r} is defined twice, as {families[s.kind].text()!r} "
                                      f"and {s.family.text()!r}")
            if s.values.shape[1] != len(self.channels):
                raise BRDFSlicesError(
                    f"{s.kind} slice ({s.theta_i:g}°, {s.theta_v:g}°) has {s.values.shape[1]} channels, "
                    f"the measurement names {len(self.channels)}")
            k = (s.kind, s.theta_i, s.theta_v)
            if k in seen:
                raise BRDFSlicesError(f"{s.kind} slice ({s.theta_i:g}°, {s.theta_v:g}°) appears twice")
            seen.add(k)
        theta = set(np.round(self.grid.theta, 9))
        for s in self.slices:
            if round(s.theta_i, 9) not in theta or round(s.theta_v, 9) not in theta:
                raise BRDFSlicesError(
                    f"slice elevations ({s.theta_i:g}°, {s.theta_v:g}°) are not on the reconstruction "
                    f"grid's θ axis {list(self.grid.theta)}")

    @property
    def families(self):
        """Every slice family: the classic ``axial`` (α) and ``diagonal`` (β), then the others
        in the order of their first slice."""
        extra = {}
        for s in self.slices:
            if s.family is not None:
                extra.setdefault(s.kind, s.family)
        return classic_families(self.alpha, self.beta) + tuple(extra.values())

    def family(self, kind):
        """The :class:`SliceFamily` named ``kind`` (classic ones with this measurement's α, β)."""
        for f in self.families:
            if f.name == kind:
                return f
        raise BRDFSlicesError(f"the measurement has no slice family {kind!r}")

    @property
    def pairs(self):
        """The measured elevation pairs, sorted."""
        return sorted({s.pair for s in self.slices})

    @property
    def n_samples(self):
        return int(sum(s.phi_v.size for s in self.slices))

    def slice(self, kind, theta_i, theta_v):
        for s in self.slices:
            if s.kind == kind and s.theta_i == theta_i and s.theta_v == theta_v:
                return s
        return None

    def samples(self):
        """All sample values, slice after slice, as one (N, channels) array."""
        return np.concatenate([s.values for s in self.slices], axis=0)

    def offsets(self):
        """Start index of each slice in :meth:`samples`."""
        return np.cumsum([0] + [s.phi_v.size for s in self.slices])[:-1]

    def geometry_key(self):
        """What a reconstruction operator depends on: grid, α, β and every sample position."""
        return (self.grid.key(), self.alpha, self.beta, tuple(s.key() for s in self.slices))
