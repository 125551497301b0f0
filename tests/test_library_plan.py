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
    """What a worker does, without Blender: the material folder built in staging with its entry
    file and committed in one rename (``library._commit``)."""
    p = task.payload
    built = os.path.join(folder, library.STAGING, f"{p['folder']}-build")
    os.makedirs(built)
    rel = f"{p['folder']}/{p['folder']}.blend"
    with open(os.path.join(built, f"{p['folder']}.blend"), "w") as f:
        f.write(p["input_sha256"])
    entry = {"name": p["name"], "folder": p["folder"], "input_sha256": p["input_sha256"],
             "settings_sha256": p["settings_sha256"], "metadata": {},
             "files": {rel: batch.file_sha256(os.path.join(built, f"{p['folder']}.blend"))}}
    with open(os.path.join(built, library.ENTRY), "w") as f:
        json.dump({"format": "brdf_slices_entry", "key": task.key, "entry": entry}, f)
    library._commit(built, folder, p["folder"], p["owned"])
    os.rmdir(os.path.join(folder, library.STAGING))
    return batch.Result(task.key, task.label, batch.DONE, value=entry)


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
    assert tasks[0].payload["owned"] == ["a/a.blend"]
    tasks, skipped, _ = library.plan(paths, str(lib), library.export_settings(method="linear"))
    assert len(tasks) == 4 and not skipped
    tasks, skipped, _ = library.plan(paths[1:2], str(lib), settings, force=True)
    assert len(tasks) == 1 and not skipped


def test_a_folder_complete_on_disk_but_unrecorded_is_adopted_never_duplicated(tmp_path):
    """The crash came between a material's commit and its record: the next plan takes the entry
    from the folder once it matches the input; a changed input or a damaged file is redone in the
    same folder; the foreign folder of the same name is left alone."""
    lib, src = tmp_path / "lib", tmp_path / "in"
    lib.mkdir()
    src.mkdir()
    paths = [str(src / "a.exr"), str(src / "b.exr")]
    for p in paths:
        (tmp_path / p).write_text(p)
    settings = library.export_settings()
    tasks, _, manifest = library.plan(paths, str(lib), settings)
    for t in tasks:
        _fake_export(str(lib), t)  # committed, and then the run died: nothing recorded
    assert manifest["entries"] == {} and not (lib / library.MANIFEST).exists()
    tasks, skipped, manifest = library.plan(paths, str(lib), settings)
    assert tasks == [] and [r.label for r in skipped] == ["a", "b"]
    assert all("now recorded" in r.reason for r in skipped)
    assert sorted(e["folder"] for e in manifest["entries"].values()) == ["a", "b"]
    library.save_manifest(str(lib), manifest)
    (lib / library.MANIFEST).unlink()
    (src / "a.exr").write_text("new content")  # checked against the input: not adopted, redone in place
    (lib / "b" / "b.blend").write_text("half")  # damaged: replaced in place
    (lib / "c").mkdir()  # not ours (no entry file): a new input "c" goes beside it
    (src / "c.exr").write_text("c")
    tasks, skipped, _ = library.plan(paths + [str(src / "c.exr")], str(lib), settings)
    assert [t.payload["folder"] for t in tasks] == ["a", "b", "c-2"] and skipped == []


def test_commit_replaces_a_folder_in_one_step_keeping_foreign_files_and_a_crash_is_undone(tmp_path):
    lib = tmp_path
    (lib / "m").mkdir()
    (lib / "m" / "m.blend").write_text("old")
    (lib / "m" / "m-1111.exr").write_text("old lut")
    (lib / "m" / "notes.txt").write_text("someone's")
    built = lib / library.STAGING / "m-build"
    built.mkdir(parents=True)
    (built / "m.blend").write_text("new")
    (built / "m-2222.exr").write_text("new lut")
    library._commit(str(built), str(lib), "m", owned=["m/m.blend", "m/m-1111.exr"])
    assert sorted(os.listdir(lib / "m")) == ["m-2222.exr", "m.blend", "notes.txt"]  # old LUT gone, notes kept
    assert (lib / "m" / "m.blend").read_text() == "new"
    assert os.listdir(lib / library.STAGING) == []
    # killed between the two renames: the previous folder is aside; the next run puts it back
    crash = lib / library.STAGING / f"m{library.PREVIOUS}1-2"
    os.rename(lib / "m", crash)
    (lib / library.STAGING / "x-build").mkdir()  # and a half-built material
    (lib / f".{library.MANIFEST}.77.tmp").write_text("{")
    library._clean_leftovers(str(lib), {"entries": {}})
    assert sorted(os.listdir(lib / "m")) == ["m-2222.exr", "m.blend", "notes.txt"]
    assert sorted(os.listdir(lib)) == ["m"]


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


HOLD = """
import sys, time
from brdf_slices.core.filelock import FileLock
with FileLock(sys.argv[1]):
    print("held", flush=True)
    time.sleep(60)
"""


def test_a_second_export_of_the_same_library_refuses_and_a_dead_holder_frees_it(tmp_path):
    """The lock is the kernel's (core.filelock): while another process holds it an export refuses
    with a message naming the folder; killed, the process leaves no stale lock behind."""
    import subprocess
    import sys
    (tmp_path / "in.exr").write_bytes(b"x")
    lib = tmp_path / "lib"
    lib.mkdir()
    holder = subprocess.Popen([sys.executable, "-c", HOLD, str(lib / library.LOCK)], stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "held"
        with pytest.raises(BRDFSlicesError, match="another export is writing this library") as error:
            library.export_library([str(tmp_path / "in.exr")], str(lib))
        assert str(lib) in str(error.value) and "remove" not in str(error.value)
    finally:
        holder.kill()
        holder.wait()
    with library._library_lock(str(lib)):  # at once after the kill: no PID, nothing stale
        with pytest.raises(BRDFSlicesError, match="another export"):  # and still exclusive
            library._library_lock(str(lib)).__enter__()
    assert (lib / library.LOCK).read_bytes() == b""


def test_a_library_folder_that_cannot_be_written_is_one_error_naming_it(tmp_path):
    (tmp_path / "in.exr").write_bytes(b"x")
    (tmp_path / "file").write_text("")
    with pytest.raises(BRDFSlicesError, match="cannot create the library folder") as error:
        library.export_library([str(tmp_path / "in.exr")], str(tmp_path / "file" / "lib"))
    assert str(tmp_path / "file" / "lib") in str(error.value)
    lib = str(tmp_path / "lib")
    os.makedirs(lib)
    enospc = OSError(28, "No space left on device")
    assert library._write_failure(BRDFSlicesError("cannot write"), lib) is None  # writable: the input's problem
    assert library._write_failure(enospc, lib) == "No space left on device"
    try:  # a writer's own message "from None" still carries the OSError it replaced
        try:
            raise enospc
        except OSError:
            raise BRDFSlicesError("cannot write the file (No space left on device)", lib) from None
    except BRDFSlicesError as replaced:
        assert library._write_failure(replaced, lib) == "No space left on device"
    refused = PermissionError(13, "Permission denied", os.path.join(lib, "x", "y.exr"))
    assert library._write_failure(refused, lib) == "Permission denied"
    elsewhere = PermissionError(13, "Permission denied", str(tmp_path / "in.exr"))  # reading an input
    assert library._write_failure(elsewhere, lib) is None
    assert library._write_failure(RuntimeError("Blender could not write"), str(tmp_path / "gone")) == \
        "the folder is gone"
