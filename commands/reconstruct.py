"""``brdfslices reconstruct MEAS -o OUT``: a slice measurement to a full BRDF file."""

import sys
import time

from ..core import io
from ..core.errors import BRDFSlicesError
from ..core.reconstruct import DEFAULT_METHOD, anisotropy, reconstruct
from .common import add_method_options, method_params


def add_arguments(parser):
    parser.add_argument("measurement", metavar="MEAS", help="slice measurement (.exr or .csv)")
    parser.add_argument("-o", "--output", required=True, metavar="OUT", help="UTIA .bin or mosaic .exr to write")
    add_method_options(parser)


def run(args):
    if not args.output.lower().endswith((".bin", ".exr")):
        raise BRDFSlicesError("the output must be a UTIA .bin or a mosaic .exr", args.output)
    io.check_not_input(args.output, args.measurement)
    m = io.read_measurement(args.measurement, check=True)
    method = args.method or DEFAULT_METHOD
    t0 = time.perf_counter()
    brdf = reconstruct(m, method, **method_params(args))
    seconds = time.perf_counter() - t0
    io.write_brdf(args.output, brdf)
    score, _ = anisotropy(m)
    print(f"{args.output}: {method} reconstruction of {m.name} ({m.n_samples} samples, anisotropy {score:.3f}) "
          f"in {seconds * 1e3:.0f} ms", file=sys.stderr)
    return 0
