"""The ./brdfslices launcher: help, unknown subcommands, and running from another folder."""

import argparse
import subprocess
import sysconfig
from pathlib import Path

from brdf_slices import cli

REPO_ROOT = Path(__file__).resolve().parent.parent
LAUNCHER = REPO_ROOT / "brdfslices"


def run_launcher(*args, cwd=None):
    return subprocess.run([str(LAUNCHER), *args], capture_output=True, text=True, timeout=120,
                          cwd=cwd, stdin=subprocess.DEVNULL)


def test_help_lists_subcommands(tmp_path):
    result = run_launcher("--help", cwd=tmp_path)  # any current folder
    assert result.returncode == 0, result.stderr
    subparsers = next(a for a in cli.build_parser()._actions if isinstance(a, argparse._SubParsersAction))
    for name in ["test", *subparsers.choices]:
        assert f"\n    {name}" in result.stdout or f"\n  {name}" in result.stdout, name
    assert list(tmp_path.iterdir()) == []


def test_unknown_subcommand_fails_clearly():
    result = run_launcher("no-such-command")
    assert result.returncode != 0
    assert "invalid choice: 'no-such-command'" in result.stderr


def test_no_subcommand_fails_with_help():
    result = run_launcher()
    assert result.returncode != 0
    assert "test" in result.stderr


def test_debian_packages_cover_bpy_libraries():
    """After setup every library bpy links is found (debian-packages.txt is complete).

    Left out: OpenImageDenoise's GPU plugins (CUDA/HIP/oneAPI drivers, loaded only on such GPUs)
    and Blender's bundled MaterialX Python modules (they find each other once imported).
    """
    bpy_dir = Path(sysconfig.get_paths()["purelib"]) / "bpy"
    optional = ("libOpenImageDenoise_device_cuda", "libOpenImageDenoise_device_hip",
                "libOpenImageDenoise_device_sycl")
    files = [bpy_dir / "__init__.so"] + [p for p in sorted((bpy_dir / "lib").glob("*.so*"))
                                         if p.is_file() and not p.name.startswith(optional)]
    assert len(files) > 10
    missing = []
    for path in files:
        result = subprocess.run(["ldd", str(path)], capture_output=True, text=True, timeout=60)
        missing += [f"{path.name}: {line.strip()}" for line in result.stdout.splitlines() if "not found" in line]
    assert not missing, "\n".join(missing)
