"""blender_manifest.toml against Blender's own validator (``blender_ext.py``, inside the bpy wheel)."""

import functools
import importlib.util
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

from brdf_slices.operators.commands import builder_path

REPO_ROOT = Path(__file__).resolve().parent.parent
MANIFEST = REPO_ROOT / "blender_manifest.toml"


def validate(path):
    """Run ``blender_ext.py validate PATH``; returns (exit code, output)."""
    result = subprocess.run(
        [sys.executable, builder_path(), "validate", str(path)],
        capture_output=True, text=True, timeout=60,
    )
    return result.returncode, result.stdout + result.stderr


def test_repository_is_a_valid_extension():
    code, output = validate(REPO_ROOT)
    assert code == 0, output
    assert "Success" in output


def test_manifest_fields():
    manifest = tomllib.loads(MANIFEST.read_text())
    assert manifest["schema_version"] == "1.0.0"
    assert manifest["id"] == "brdf_slices"
    assert manifest["name"] == "BRDF Slices"
    assert manifest["type"] == "add-on"
    assert manifest["blender_version_min"] == "4.5.0"
    assert manifest["license"] == ["SPDX:GPL-3.0-or-later"]
    assert set(manifest["permissions"]) == {"files"}


@pytest.mark.parametrize("old, new, complaint", [
    ('tagline = "Anisotropic materials from slice-measured BRDFs"',
     'tagline = "Anisotropic materials from slice-measured BRDFs."', "tagline"),
    ('id = "brdf_slices"', 'id = "brdf-slices"', "id"),
    ('blender_version_min = "4.5.0"', 'blender_version_min = "four"', "blender_version_min"),
])
def test_broken_manifest_fails(tmp_path, old, new, complaint):
    text = MANIFEST.read_text()
    assert old in text, "the test's copy of the manifest line is out of date"
    (tmp_path / "blender_manifest.toml").write_text(text.replace(old, new))
    (tmp_path / "__init__.py").write_text("")
    code, output = validate(tmp_path)
    assert code != 0, output
    assert complaint in output


@functools.cache
def _load_blender_ext():
    spec = importlib.util.spec_from_file_location("blender_ext", builder_path())
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.mark.parametrize("path, packaged", [
    ("__init__.py", True),
    ("core/brdf.py", True),
    ("cli.py", True),
    ("blender_manifest.toml", True),
    ("LICENSE", True),
    ("wheels/", True),
    ("tests/", False),
    ("docs/", False),
    ("benchmarks/", False),
    (".venv/", False),
    (".ci/", False),
    ("out/", False),
    ("core/__pycache__/", False),
    ("brdfslices", False),
    ("requirements.txt", False),
    ("debian-packages.txt", False),
    ("pytest.ini", False),
])
def test_build_excludes_development_files(path, packaged):
    """The [build] exclude patterns, as Blender's builder matches them (directories end in /)."""
    matcher = _load_blender_ext().PathPatternMatch(tomllib.loads(MANIFEST.read_text())["build"]["paths_exclude_pattern"])
    assert matcher.test_path(path) is not packaged
