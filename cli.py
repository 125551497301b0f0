"""The ``brdfslices`` command line: one handler for ``./brdfslices``, ``blender -c brdf_slices``
and ``blender -b -P scripts/run.py -- ...``.

Each subcommand lives in a module exposing ``add_arguments(parser)`` and ``run(args) -> int``;
modules are imported when the parser is built and must not import bpy at module level
(subcommands that need Blender import it inside ``run``).  Errors of the project's own type
are printed as ``brdfslices: error: MESSAGE`` and give exit code 1.
"""

import argparse
import importlib
import sys
import warnings

from .core.errors import BRDFSlicesError, BRDFSlicesWarning

# name -> (module relative to this package, one-line help)
SUBCOMMANDS = {
    "simulate": (".commands.simulate", "full BRDF (.bin or mosaic .exr) to a slice measurement file"),
    "reconstruct": (".commands.reconstruct", "slice measurement to a full BRDF (.bin or mosaic .exr)"),
    "evaluate": (".commands.evaluate", "simulate, reconstruct with each method and compare with the reference"),
    "bench": (".commands.bench", "speed benchmark of the reconstruction operators"),
    "plan": (".commands.plan", "which measurement plan to use: candidate plans simulated at an equal sample count"),
    "demo": (".commands.demo", "the main job on built-in data, into out/demo/"),
    "bake": (".shading.commands", "bake a BRDF into a lookup texture EXR"),
    "render": (".shading.commands", "render the canonical preview sphere in Blender"),
    "reference-render": (".shading.commands", "render the canonical preview with the numpy reference renderer"),
    "material": (".operators.commands", "import, reconstruct, bake and save a material .blend"),
    "build": (".operators.commands", "build the installable extension zips"),
    "library": (".operators.commands", "export measurements as a Blender asset library"),
}


def build_parser():
    parser = argparse.ArgumentParser(
        prog="brdfslices", description="BRDF Slices: slice-measured anisotropic BRDFs",
        epilog="The launcher ./brdfslices also runs the test suite: ./brdfslices test [pytest options]")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    for name, (module_name, help_text) in SUBCOMMANDS.items():
        try:
            module = importlib.import_module(module_name, __package__)
        except ModuleNotFoundError as error:
            if error.name and error.name.startswith(__package__):
                continue  # subcommand not available in this build
            raise
        suffix = name.replace("-", "_")
        adder = getattr(module, "add_arguments_" + suffix, None) or getattr(module, "add_arguments", None)
        runner = getattr(module, "run_" + suffix, None) or getattr(module, "run", None)
        if adder is None or runner is None:
            continue  # the module does not provide this subcommand (yet)
        p = sub.add_parser(name, help=help_text, description=help_text)
        adder(p)
        p.set_defaults(_run=runner)
    return parser


def _show_warning(message, category, filename, lineno, file=None, line=None):
    """The project's warnings as one line for people; others as Python shows them."""
    if issubclass(category, BRDFSlicesWarning):
        print(f"brdfslices: warning: {message}", file=sys.stderr)
    else:
        _python_show_warning(message, category, filename, lineno, file, line)


_python_show_warning = warnings.showwarning


def main(argv=None):
    """Run one subcommand; returns the process exit code."""
    warnings.showwarning = _show_warning
    try:  # Ctrl-C while the parser imports the subcommands is an interrupt like any other
        args = build_parser().parse_args(sys.argv[1:] if argv is None else argv)
        return int(args._run(args) or 0)
    except BRDFSlicesError as error:
        print(f"brdfslices: error: {error}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("brdfslices: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
