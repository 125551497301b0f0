"""Run a BRDF Slices subcommand inside Blender: ``blender -b -P scripts/run.py -- SUBCOMMAND ...``

The same handler as ``blender -c brdf_slices ...`` and ``./brdfslices ...`` (``cli.main``).
Blender ignores Python errors of a ``-P`` script in its exit code, so this script exits with
the subcommand's code itself: 0 on success, non-zero on any failure.

Which package it runs: the enabled BRDF Slices extension (``bl_ext.<repo>.brdf_slices``) when
there is one, else the package this script lies in (``scripts/..``), loaded by file location
under the name ``brdf_slices`` (sys.path is not changed).

Examples::

    blender -b -P scripts/run.py -- material measurement.exr -o fabric.blend
    blender -b -P scripts/run.py -- --help
"""

import importlib.util
import os
import sys


def _package():
    for name, module in list(sys.modules.items()):
        if name.startswith("bl_ext.") and name.count(".") == 2 and name.endswith(".brdf_slices"):
            return module
    if "brdf_slices" in sys.modules:
        return sys.modules["brdf_slices"]
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    spec = importlib.util.spec_from_file_location("brdf_slices", os.path.join(root, "__init__.py"),
                                                  submodule_search_locations=[root])
    module = importlib.util.module_from_spec(spec)
    sys.modules["brdf_slices"] = module  # relative imports inside the package need it
    spec.loader.exec_module(module)
    return module


def main():
    argv = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else []
    try:
        package = _package()
        handler = importlib.import_module(package.__name__ + ".operators.cli_handler")
        code = handler.handle(argv)
    except Exception:
        import traceback
        traceback.print_exc()
        code = 1
    sys.stdout.flush()
    sys.stderr.flush()
    return code


if __name__ == "__main__":
    sys.exit(main())
