"""``./brdfslices build``: per-platform zips made by Blender's own builder, with the OpenEXR
wheels for CPython 3.11 and 3.13, validated, holding the package and nothing of development."""

import subprocess
import sys
import zipfile

import pytest

from extension_harness import REPO, all_zips

PLATFORMS = ("linux_x64", "windows_x64", "macos_x64", "macos_arm64")


@pytest.fixture(scope="module")
def zips(tmp_path_factory):
    return {z.rsplit("-", 1)[1][:-4]: z for z in all_zips(tmp_path_factory.mktemp("dist"))}


def test_one_zip_per_platform(zips):
    assert sorted(zips) == sorted(PLATFORMS)


@pytest.mark.parametrize("platform", PLATFORMS)
def test_zip_validates_and_holds_its_wheels(zips, platform):
    from brdf_slices.operators import commands
    path = zips[platform]
    result = subprocess.run([sys.executable, commands.builder_path(), "validate", path], capture_output=True,
                            text=True)
    assert result.returncode == 0, result.stdout + result.stderr
    with zipfile.ZipFile(path) as z:
        names = z.namelist()
        manifest = z.read("blender_manifest.toml").decode()
    wheels = sorted(n for n in names if n.startswith("wheels/"))
    assert len(wheels) == 2, wheels
    assert [w.split("-")[2] for w in wheels] == ["cp311", "cp313"]
    assert all(w.startswith("wheels/openexr-3.5.3-") for w in wheels)  # numpy is Blender's own
    blender_platform = platform.replace("_", "-")
    assert all(blender_platform in commands.wheel_platforms(w.split("/")[1]) for w in wheels)
    generated = manifest.split("[build.generated]")[1]
    assert f'platforms = ["{blender_platform}"]' in generated
    for w in wheels:
        assert "./" + w in generated


def test_zip_holds_the_package_and_no_development_files(zips):
    with zipfile.ZipFile(zips["linux_x64"]) as z:
        names = set(z.namelist())
    for required in ("__init__.py", "cli.py", "blender_manifest.toml", "operators/__init__.py",
                     "operators/importer.py", "operators/cli_handler.py", "core/reconstruct/__init__.py",
                     "shading/material.py", "scripts/run.py"):
        assert required in names, required
    for name in names:
        top = name.split("/")[0]
        assert top not in ("tests", "docs", "benchmarks", ".venv", ".git", ".ci", "out", "dist"), name
        assert "__pycache__" not in name and not name.endswith(".pyc"), name
    assert "brdfslices" not in names and "requirements.txt" not in names


def test_committed_manifest_is_not_edited(zips):
    text = (REPO / "blender_manifest.toml").read_text()
    assert "wheels" not in text.split("[")[0]


def test_staged_manifest_puts_keys_before_tables():
    from brdf_slices.operators.commands import staged_manifest
    text = staged_manifest('id = "x"\n\n[permissions]\nfiles = "y"\n', ["a-1-cp311-cp311-win_amd64.whl"],
                           ["windows-x64"])
    head, _, tail = text.partition("[permissions]")
    assert 'platforms = ["windows-x64"]' in head and '"./wheels/a-1-cp311-cp311-win_amd64.whl"' in head
    assert 'files = "y"' in tail


def test_wheel_platform_tags():
    from brdf_slices.operators.commands import wheel_platforms
    assert wheel_platforms("openexr-3.5.3-cp311-cp311-manylinux_2_28_x86_64.whl") == {"linux-x64"}
    assert wheel_platforms("openexr-3.5.3-cp313-cp313-win_amd64.whl") == {"windows-x64"}
    assert wheel_platforms("openexr-3.5.3-cp311-cp311-macosx_10_15_x86_64.whl") == {"macos-x64"}
    assert wheel_platforms("openexr-3.5.3-cp311-cp311-macosx_11_0_arm64.whl") == {"macos-arm64"}
    assert wheel_platforms("x-1-cp311-cp311-macosx_10_9_universal2.whl") == {"macos-x64", "macos-arm64"}
    assert wheel_platforms("x-1-cp311-cp311-manylinux_2_28_aarch64.whl") == set()
