"""Argument helpers shared by the CLI subcommands."""

import os

from ..core.errors import BRDFSlicesError


def add_slice_options(parser):
    parser.add_argument("--alpha", type=float, default=180.0, help="axial slice azimuth difference α (degrees)")
    parser.add_argument("--beta", type=float, default=180.0, help="diagonal slice azimuth difference β (degrees)")


def add_method_options(parser, default=None):
    parser.add_argument("--method", default=default, help="reconstruction method (default: the project's default)")
    parser.add_argument("--param", action="append", default=[], metavar="NAME=VALUE",
                        help="method parameter, e.g. --param min_delta_theta=30 (repeatable)")


def method_params(args):
    params = {}
    for item in args.param:
        name, sep, value = item.partition("=")
        if not sep or not name:
            raise BRDFSlicesError(f"--param takes NAME=VALUE, got {item!r}")
        params[name.strip()] = value.strip()
    return params


def parse_pairs(text):
    """'15:75,30:60' -> [(15.0, 75.0), (30.0, 60.0)]."""
    pairs = []
    for item in filter(None, (p.strip() for p in text.split(","))):
        a, sep, b = item.partition(":")
        try:
            pairs.append((float(a), float(b)))
        except ValueError:
            raise BRDFSlicesError(f"--pairs takes THETA_I:THETA_V,... in degrees, got {item!r}") from None
        if not sep:
            raise BRDFSlicesError(f"--pairs takes THETA_I:THETA_V,... in degrees, got {item!r}")
    return pairs


def output_folder(path):
    folder = os.path.dirname(os.path.abspath(path))
    if not os.path.isdir(folder):
        raise BRDFSlicesError(f"the output folder {folder} does not exist", path)
