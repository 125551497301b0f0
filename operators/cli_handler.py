"""The command-line handler: ``blender -c brdf_slices SUBCOMMAND ...`` runs ``cli.main``.

Blender only accepts identifiers as command ids (``register_cli_command`` raises ValueError for
``brdf-slices``: "The command id is not a valid identifier"), so the id is ``brdf_slices``.
``./brdfslices`` (the bpy module) and ``scripts/run.py`` (``blender -b -P``) call the same
:func:`handle`.
"""

COMMAND_ID = "brdf_slices"
_handles = []


def handle(argv):
    """Run ``cli.main(argv)`` and return its exit code (any unexpected exception gives 1)."""
    from .. import cli
    try:
        return cli.main(list(argv))
    except SystemExit as exit_:  # argparse --help / usage errors
        code = exit_.code
        return code if isinstance(code, int) else (0 if code is None else 1)
    except Exception:
        import traceback
        traceback.print_exc()
        return 1


def register():
    import bpy
    if not _handles:
        _handles.append(bpy.utils.register_cli_command(COMMAND_ID, handle))


def unregister():
    import bpy
    while _handles:
        bpy.utils.unregister_cli_command(_handles.pop())
