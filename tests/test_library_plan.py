"""The library writer's plain-Python side (no Blender): inputs, catalog file, manifest, incremental
plan, folder names, the anisotropy-axis estimate."""

import dataclasses
import json
import os

import pytest

from brdf_slices.core import batch, models, slices
from brdf_slices.core.errors import BRDFSlicesError
from brdf_slices.operators import library


def test_collect_inputs_walks_folders_and_skips_hidden_and_the_output(tmp_path):
    (tmp_path / "in" / "sub").mkdir(parents=True)
    (tmp_path / "in" / ".hidden").mkdir()
    for rel in ("in/a.exr", "in/sub/b.bin", "in/c.txt", "in/.d.exr", "in/.hidden/e.exr", "in/lib/x/x.bin",
                "single.csv"):
        (tmp_path / rel).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / rel).write_bytes(b"")
    found = library.collect_inputs([tmp_path / "in", tmp_path / "single.csv", tmp_path / "in" / "a.exr"],
                                   exclude=tmp_path / "in" / "lib")
    rel = [os.path.relpath(p, tmp_path) for p in found]
    assert rel == ["in/a.exr", os.path.join("in", "sub", "b.bin"), "single.csv"]


def test_catalog_file_is_merged_and_written_only_when_needed(tmp_path):
    cats = tmp_path / library.CATALOGS
    foreign = "VERSION 1\n\n0b0b0b0b-0000-4000-8000-000000000000:Other/Stuff:Other-Stuff\n"
    cats.write_text(foreign)
    cid = library.update_catalogs(tmp_path, "BRDF Slices")
    text = cats.read_text()
    assert text.startswith(foreign) and f"{cid}:BRDF Slices:BRDF Slices" in text
    mtime = cats.stat().st_mtime_ns
    assert library.update_catalogs(tmp_path, "BRDF Slices") == cid == library.catalog_uuid("BRDF Slices")
    assert cats.stat().st_mtime_ns == mtime and cats.read_text() == text
    # a fresh library gets Blender's header
    (tmp_path / "new").mkdir()
    library.update_catalogs(tmp_path / "new", "Fabrics/Measured")
    assert "VERSION 1" in (tmp_path / "new" / library.CATALOGS).read_text()


def _fake_export(folder, task):
    """What a worker returns, with files written for real (no Blender)."""
    p = task.payload
    os.makedirs(os.path.join(folder, p["folder"]), exist_ok=True)
    rel = f"{p['folder']}/{p['folder']}.blend"
    with open(os.path.join(folder, rel), "w") as f:
        f.write(p["input_sha256"])
    return batch.Result(task.key, task.label, batch.DONE, value={
        "name": p["name"], "folder": p["folder"], "input_sha256": p["input_sha256"],
        "settings_sha256": p["settings_sha256"], "files": {rel: batch.file_sha256(os.path.join(folder, rel))},
        "metadata": {}})


def test_plan_skips_unchanged_and_redoes_changed_inputs_settings_and_damaged_outputs(tmp_path):
    lib = tmp_path / "lib"
    lib.mkdir()
    (lib / "b").mkdir()  # somebody else's folder: not ours to overwrite
    inputs = tmp_path / "in"
    (inputs / "x").mkdir(parents=True)
    paths = [str(inputs / "a.exr"), str(inputs / "b.exr"), str(inputs / "x" / "a.csv"), str(inputs / "gone.exr")]
    for p in paths[:3]:
        with open(p, "w") as f:
            f.write(p)
    settings = library.export_settings()
    tasks, skipped, manifest = library.plan(paths, str(lib), settings)
    assert skipped == [] and [t.payload["folder"] for t in tasks] == ["a", "b-2", "a-2", "gone"]
    assert [t.label for t in tasks] == ["a", "b-2", "a-2", "gone"]
    assert tasks[3].payload["input_sha256"] is None  # missing: it will fail as its own task
    results = [_fake_export(str(lib), t) for t in tasks[:3]]
    assert library.save_manifest(str(lib), library.apply_results(str(lib), manifest, results))
    assert not library.save_manifest(str(lib), library.load_manifest(str(lib)))  # idempotent

    tasks, skipped, _ = library.plan(paths, str(lib), settings)
    assert [t.label for t in tasks] == ["gone"] and [r.label for r in skipped] == ["a", "b-2", "a-2"]
    with open(paths[0], "a") as f:
        f.write("changed")
    (lib / "a-2" / "a-2.blend").write_text("damaged")
    tasks, skipped, _ = library.plan(paths, str(lib), settings)
    assert [t.label for t in tasks] == ["a", "a-2", "gone"] and [r.label for r in skipped] == ["b-2"]
    assert tasks[0].payload["folder"] == "a"  # an entry keeps its folder
    tasks, skipped, _ = library.plan(paths, str(lib), library.export_settings(method="linear"))
    assert len(tasks) == 4 and not skipped
    tasks, skipped, _ = library.plan(paths[1:2], str(lib), settings, force=True)
    assert len(tasks) == 1 and not skipped


def test_crafted_input_names_become_safe_folders(tmp_path):
    lib = tmp_path / "lib"
    lib.mkdir()
    tasks, _, _ = library.plan([str(tmp_path / "..\\..\\evil:name?.exr"), str(tmp_path / "CON.exr")], str(lib),
                               library.export_settings())
    folders = [t.payload["folder"] for t in tasks]
    assert folders == ["evil_name", "_CON"], folders
    assert all(os.sep not in f and ".." not in f for f in folders)


def test_damaged_manifest_is_an_error_naming_it(tmp_path):
    (tmp_path / library.MANIFEST).write_text("{not json")
    with pytest.raises(BRDFSlicesError, match=library.MANIFEST):
        library.load_manifest(str(tmp_path))
    (tmp_path / library.MANIFEST).write_text(json.dumps({"format": "brdf_slices_library", "version": 99,
                                                         "entries": {}}))
    with pytest.raises(BRDFSlicesError, match="newer version"):
        library.load_manifest(str(tmp_path))


def test_anisotropy_axis_follows_the_material_rotation():
    base = models.Ward(rho_d=(0.1, 0.1, 0.1), rho_s=(0.5, 0.5, 0.5), alpha_x=0.08, alpha_y=0.3, rotation=0.0)
    axes = [library.anisotropy_axis(slices.simulate(models.tabulate(dataclasses.replace(base, rotation=r))))
            for r in (0.0, 30.0, 75.0)]
    for axis, r in zip(axes[1:], (30.0, 75.0)):
        shift = (axis - axes[0]) % 180.0
        assert abs(shift - r) <= 4.0, (axes, r)
    iso = models.Ward(rho_d=(0.1, 0.1, 0.1), rho_s=(0.5, 0.5, 0.5), alpha_x=0.2, alpha_y=0.2)
    assert library.anisotropy_axis(slices.simulate(models.tabulate(iso))) is None


def test_a_second_export_of_the_same_library_refuses_to_start(tmp_path):
    (tmp_path / "in.exr").write_bytes(b"x")
    lib = tmp_path / "lib"
    lib.mkdir()
    (lib / library.LOCK).write_text(str(os.getppid()))  # a running process holds it
    with pytest.raises(BRDFSlicesError, match="another export"):
        library.export_library([str(tmp_path / "in.exr")], str(lib))
    assert (lib / library.LOCK).read_text() == str(os.getppid())
    (lib / library.LOCK).write_text("999999999")  # its process is gone: taken over, then released
    with library._library_lock(str(lib)):
        assert (lib / library.LOCK).read_text() == str(os.getpid())
    assert not (lib / library.LOCK).exists()
