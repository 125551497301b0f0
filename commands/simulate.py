"""``brdfslices simulate REF -o MEAS``: a full BRDF to a slice measurement file."""

import sys

from ..core import io, measurement_io
from ..core.slices import measurement_plan, simulate
from .common import add_slice_options, parse_pairs


def add_arguments(parser):
    parser.add_argument("reference", metavar="REF", help="full BRDF: UTIA .bin or mosaic .exr")
    parser.add_argument("-o", "--output", required=True, metavar="MEAS",
                        help="measurement file to write (always the project's EXR measurement format)")
    add_slice_options(parser)
    parser.add_argument("--samples", type=int, default=None, help="samples per slice (default: the grid's φ count)")
    parser.add_argument("--phi-offset", type=float, default=0.0, help="azimuth of the first sample (degrees)")
    parser.add_argument("--pairs", default=None, metavar="TI:TV,...",
                        help="measure only these elevation pairs (device mode); default all with θi ≤ θv")


def run(args):
    brdf = io.read_brdf(args.reference, check=True)
    pairs = parse_pairs(args.pairs) if args.pairs else None
    plan = measurement_plan(brdf.grid, pairs=pairs, n_samples=args.samples, phi_offset=args.phi_offset)
    m = simulate(brdf, alpha=args.alpha, beta=args.beta, plan=plan)
    measurement_io.write_measurement(args.output, m)
    print(f"{args.output}: {len(m.slices)} slices over {len(m.pairs)} elevation pairs, {m.n_samples} samples "
          f"(α = {m.alpha:g}°, β = {m.beta:g}°)", file=sys.stderr)
    return 0
