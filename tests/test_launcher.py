"""The ./brdfslices launcher: help, unknown subcommands, and running from another folder."""

import argparse
import subprocess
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
