"""The ./brdfslices launcher: help, unknown subcommands, and running from another folder."""

import argparse
import subprocess
import sysconfig
from pathlib import Path

import pytest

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


def _fake_shim(folder, name):
    """A pyenv-like shim that fails (pyenv's global version is another one)."""
    shim = folder / name
    shim.write_text('#!/bin/sh\necho "pyenv: python3.13: command not found" >&2\nexit 127\n')
    shim.chmod(0o755)
    return shim


def test_which_python_skips_a_failing_shim_and_finds_the_real_binary(tmp_path):
    """The launcher finds a working Python 3.13 past a shim that fails (facts §7), and names the
    real binary, so the venv does not depend on pyenv's global version."""
    import os
    real = subprocess.run([str(LAUNCHER), "which-python", "3.13"], capture_output=True, text=True, timeout=60)
    if real.returncode != 0:
        pytest.skip("no Python 3.13 on this machine")
    _fake_shim(tmp_path, "python3.13")
    env = dict(os.environ, PATH=f"{tmp_path}:{os.environ['PATH']}")
    result = subprocess.run([str(LAUNCHER), "which-python", "3.13"], capture_output=True, text=True, timeout=60,
                            env=env)
    assert result.returncode == 0, result.stderr
    found = result.stdout.strip()
    assert found != str(tmp_path / "python3.13") and "/shims/" not in found
    check = subprocess.run([found, "-c", "import sys; print(sys.version_info[:2])"], capture_output=True, text=True)
    assert check.stdout.strip() == "(3, 13)"


def test_which_python_says_what_is_missing(tmp_path):
    """With no Python 3.99 anywhere it fails with one line naming what it looked for."""
    _fake_shim(tmp_path, "python3.99")
    env = {"PATH": f"{tmp_path}:/usr/bin:/bin", "HOME": str(tmp_path)}
    result = subprocess.run([str(LAUNCHER), "which-python", "3.99"], capture_output=True, text=True, timeout=60,
                            env=env)
    assert result.returncode != 0
    assert "no working Python 3.99 found" in result.stderr and "Traceback" not in result.stderr
