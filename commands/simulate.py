"""``brdfslices simulate REF -o MEAS``: a full BRDF to a slice measurement file."""

import sys

from ..core import io
from ..core.errors import BRDFSlicesError
from ..core.measurement import RETRO, SliceFamily
from ..core.slices import measurement_plan, simulate
from .common import add_slice_options, parse_pairs


def add_arguments(parser):
    parser.add_argument("reference", metavar="REF", help="full BRDF: UTIA .bin or mosaic .exr")
    parser.add_argument("-o", "--output", required=True, metavar="MEAS",
                        help="measurement file to write: .csv as CSV, any other name in the project's EXR "
                             "measurement format")
    add_slice_options(parser)
    parser.add_argument("--samples", type=int, default=None, help="samples per slice (default: the grid's φ count)")
    parser.add_argument("--phi-offset", type=float, default=0.0, help="azimuth of the first sample (degrees)")
    parser.add_argument("--pairs", default=None, metavar="TI:TV,...",
                        help="measure only these elevation pairs (device mode); default all with θi ≤ θv")
    parser.add_argument("--family", action="append", default=[], metavar="NAME:TYPE:OFFSET",
                        help="also measure a slice family in every pair with θi, θv > 0: TYPE axial "
                             "(φi = φv − OFFSET) or diagonal (φi = 360 − φv + OFFSET); 'retro' is the "
                             "retro-reflection slice retro:axial:0 (repeatable)")


def parse_family(text):
    """``retro`` or ``NAME:TYPE:OFFSET`` -> SliceFamily."""
    if text == "retro":
        return RETRO
    parts = text.split(":")
    if len(parts) != 3:
        raise BRDFSlicesError(f"--family {text!r} is not 'retro' or NAME:TYPE:OFFSET (e.g. retro:axial:0)")
    return SliceFamily.parse(" ".join(parts))


def run(args):
    io.check_not_input(args.output, args.reference)
    brdf = io.read_brdf(args.reference, check=True)
    pairs = parse_pairs(args.pairs) if args.pairs else None
    families = tuple(parse_family(f) for f in args.family)
    plan = measurement_plan(brdf.grid, pairs=pairs, n_samples=args.samples, phi_offset=args.phi_offset,
                            families=families)
    m = simulate(brdf, alpha=args.alpha, beta=args.beta, plan=plan)
    io.write_measurement(args.output, m)  # by name: .csv as CSV (it wrote an EXR named .csv), else EXR
    print(f"{args.output}: {len(m.slices)} slices over {len(m.pairs)} elevation pairs, {m.n_samples} samples "
          f"(α = {m.alpha:g}°, β = {m.beta:g}°{''.join(f', {f.name}' for f in families)})", file=sys.stderr)
    return 0
