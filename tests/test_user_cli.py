"""What a user of the command line saw, each fixed: a corrupt EXR printed the OpenEXR library's
own lines before the one error, every command spent ~2.5 s building model families it never
used (and Ctrl-C then gave a traceback), ``render``/``reference-render -o x.jpg`` wrote an EXR
named .jpg, a one-channel BRDF's reference render was grey under a coloured environment while
Blender rendered it in colour, and ``material -o missing/x.blend`` on bad input left the folder it
made."""

import os
import subprocess
import sys
import textwrap

import numpy as np
import pytest

from brdf_slices import cli
from brdf_slices.core import io, models
from brdf_slices.core.brdf import TabulatedBRDF
from brdf_slices.core.formats.exr import read_exr, write_exr
from brdf_slices.core.slices import simulate

ENV = {**os.environ, "PYTHONWARNINGS": "ignore"}


def small_brdf(channels=("R", "G", "B")):
    brdf = models.tabulate(models.demo_fabric(), name="fabric")
    if len(channels) == 1:
        brdf = TabulatedBRDF(brdf.grid, brdf.values.mean(axis=-1, keepdims=True), channels=channels, name="grey")
    return brdf


def run_cli(*args):
    return subprocess.run([sys.executable, "-m", "brdf_slices.cli", *args], capture_output=True, text=True,
                          env=ENV, timeout=120)


@pytest.mark.parametrize("cut", ["header", "pixels"])
def test_a_corrupt_exr_gives_one_error_line_and_nothing_else(tmp_path, cut):
    good = tmp_path / "m.exr"
    io.write_measurement(good, simulate(small_brdf()))
    data = good.read_bytes()
    bad = tmp_path / "bad.exr"
    bad.write_bytes(data[:400] if cut == "header" else data[:len(data) - 200])
    result = run_cli("reconstruct", str(bad), "-o", str(tmp_path / "out.bin"))
    assert result.returncode == 1
    assert result.stdout == ""
    lines = result.stderr.splitlines()
    assert len(lines) == 1, result.stderr
    assert lines[0].startswith(f"brdfslices: error: {bad}: cannot read the EXR ")
    assert "corrupt or truncated" in lines[0] and "Invalid part index" not in lines[0]
    assert not (tmp_path / "out.bin").exists()


def test_a_good_exr_read_prints_nothing(tmp_path, capfd):
    path = tmp_path / "a.exr"
    write_exr(path, {"R": np.ones((2, 3), np.float32)})
    channels, _ = read_exr(path)
    assert channels["R"].shape == (2, 3)
    out, err = capfd.readouterr()
    assert (out, err) == ("", "")


def test_exr_reads_from_several_threads_keep_the_process_output(tmp_path):
    """Three threads reading good and corrupt EXRs swapped the process's stdout/stderr descriptors
    under each other and left both on a deleted temporary file: every later line was lost (review)."""
    import threading
    from brdf_slices.core.errors import BRDFSlicesError
    good = tmp_path / "a.exr"
    write_exr(good, {"R": np.ones((2, 3), np.float32)})
    bad = tmp_path / "bad.exr"
    bad.write_bytes(good.read_bytes()[:60])
    before = [os.readlink(f"/proc/self/fd/{fd}") for fd in (1, 2)] if os.path.isdir("/proc/self/fd") else None

    def read_many():
        for k in range(200):
            try:
                read_exr(good if k % 2 else bad)
            except BRDFSlicesError:
                pass
    threads = [threading.Thread(target=read_many) for _ in range(3)]
    for t in threads:
        t.start()
    read_many()
    for t in threads:
        t.join()
    if before is not None:
        assert [os.readlink(f"/proc/self/fd/{fd}") for fd in (1, 2)] == before


def test_the_parser_builds_no_model_family():
    """Each command built the plan advisor's families (~2.5 s) to list their names in --help."""
    code = textwrap.dedent("""
        from brdf_slices.core import models
        calls = []
        models.generality_families = lambda: calls.append(1) or {}
        from brdf_slices import cli
        cli.build_parser()
        print(len(calls))
    """)
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=ENV, timeout=60)
    assert result.stdout.strip() == "0", result.stderr


def test_the_plan_sets_are_the_model_families():
    from brdf_slices.core import plan
    assert plan.DEFAULT_SETS == ("demo",) + tuple(models.generality_families())


def test_ctrl_c_while_the_parser_is_built_is_one_line(monkeypatch, capsys):
    def interrupted():
        raise KeyboardInterrupt
    monkeypatch.setattr(cli, "build_parser", interrupted)
    assert cli.main(["reconstruct", "x.exr", "-o", "y.bin"]) == 130
    assert capsys.readouterr().err == "brdfslices: interrupted\n"


@pytest.mark.parametrize("command", ["render", "reference-render"])
@pytest.mark.parametrize("name", ["out.jpg", "out", "out.tif"])
def test_an_image_name_other_than_exr_or_png_is_refused(tmp_path, capsys, command, name):
    io.write_brdf(tmp_path / "b.exr", small_brdf())
    assert cli.main([command, str(tmp_path / "b.exr"), "-o", str(tmp_path / name), "--size", "8"]) == 1
    assert "the output must be an .exr (linear float) or a .png (8-bit sRGB) image" in capsys.readouterr().err
    assert sorted(os.listdir(tmp_path)) == ["b.exr"]


def test_a_one_channel_brdf_reflects_the_colours_of_the_environment(tmp_path):
    """The Blender render of a one-channel LUT is coloured by the light; the reference was the
    light's luminance (grey)."""
    height, width = 8, 16
    sky = np.zeros((height, width), np.float32)
    env = {"R": sky + 2.0, "G": sky + 0.5, "B": sky + 0.1}
    write_exr(tmp_path / "env.exr", env)
    grey, rgb = small_brdf(("Y",)), small_brdf()
    rgb = TabulatedBRDF(grey.grid, np.repeat(grey.values, 3, axis=-1), name="grey")
    io.write_brdf(tmp_path / "grey.exr", grey)
    io.write_brdf(tmp_path / "rgb.exr", rgb)
    images = {}
    for name in ("grey", "rgb"):
        out = tmp_path / f"{name}_render.exr"
        assert cli.main(["reference-render", str(tmp_path / f"{name}.exr"), "-o", str(out), "--size", "16",
                         "--env", str(tmp_path / "env.exr"), "--env-lights", "16"]) == 0
        channels, _ = read_exr(out)
        images[name] = np.stack([channels[c] for c in "RGB"], axis=-1)
    np.testing.assert_allclose(images["grey"], images["rgb"], rtol=1e-6, atol=1e-7)
    lit = images["grey"][..., 1] > 0
    np.testing.assert_allclose(images["grey"][lit][:, 0] / images["grey"][lit][:, 1], 4.0, rtol=1e-4)


@pytest.mark.blender
def test_material_that_fails_leaves_no_folder_it_made(tmp_path, capsys):
    """``material`` makes a missing output folder (its contract); on bad input it left it behind."""
    (tmp_path / "bad.csv").write_text("kind,theta_i\nsideways,abc\n")
    missing = tmp_path / "no" / "such"
    assert cli.main(["material", str(tmp_path / "bad.csv"), "-o", str(missing / "x.blend")]) == 1
    assert "bad.csv" in capsys.readouterr().err
    assert sorted(os.listdir(tmp_path)) == ["bad.csv"]


def test_material_never_replaces_an_existing_blend_unasked(tmp_path, capsys):
    """``material -o scene.blend`` replaced an artist's file without a word (Blender's .blend1 aside)."""
    io.write_brdf(tmp_path / "b.exr", small_brdf())
    scene = tmp_path / "scene.blend"
    scene.write_bytes(b"BLENDER-v405 an artist's scene")
    assert cli.main(["material", str(tmp_path / "b.exr"), "-o", str(scene)]) == 1
    err = capsys.readouterr().err
    assert "scene.blend" in err and "--overwrite" in err
    assert scene.read_bytes() == b"BLENDER-v405 an artist's scene"
    assert sorted(os.listdir(tmp_path)) == ["b.exr", "scene.blend"]


def test_simulate_into_a_csv_writes_a_csv(tmp_path):
    """``simulate -o meas.csv`` wrote the EXR format under the .csv name."""
    io.write_brdf(tmp_path / "b.bin", small_brdf())
    assert cli.main(["simulate", str(tmp_path / "b.bin"), "-o", str(tmp_path / "m.csv"), "--pairs", "15:30,30:15",
                     "--samples", "12"]) == 0
    assert (tmp_path / "m.csv").read_text().startswith("# brdf-slices-measurement csv")
    m = io.read_measurement(tmp_path / "m.csv")
    assert len(m.slices) == 4 and m.n_samples == 48


@pytest.mark.blender
def test_ctrl_c_while_blender_starts_is_raised_after_it(tmp_path):
    """Ctrl-C in the first seconds of ``material`` or ``render`` (inside ``import bpy``) was swallowed
    by Blender's start-up scripts: a cascade of tracebacks, then ``enum "CYCLES" not found``."""
    code = textwrap.dedent("""
        import os, signal, sys
        from brdf_slices.shading.commands import import_blender
        class CtrlCWhileImporting:   # Ctrl-C as Blender's start-up loads Cycles, whatever the machine's speed
            def find_spec(self, name, path=None, target=None):
                if name == "cycles":
                    sys.meta_path.remove(self)
                    os.kill(os.getpid(), signal.SIGINT)
                return None
        sys.meta_path.insert(0, CtrlCWhileImporting())
        try:
            import_blender()
            print("no interrupt")
        except KeyboardInterrupt:
            import bpy
            bpy.context.scene.render.engine = "CYCLES"
            print("held", bpy.context.scene.render.engine)
    """)
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120,
                            env={**ENV, "TMPDIR": str(tmp_path)})
    assert result.stdout.strip().splitlines()[-1] == "held CYCLES", result.stdout + result.stderr
    assert "Traceback" not in result.stderr, result.stderr


@pytest.mark.blender
def test_ctrl_c_during_the_render_writes_nothing(tmp_path):
    """Ctrl-C during ``render``: Cycles swallowed it (a traceback), wrote the image and the command
    said 'wrote' with exit code 0."""
    io.write_brdf(tmp_path / "b.exr", small_brdf())
    code = textwrap.dedent("""
        import os, signal, sys
        import bpy
        from brdf_slices import cli
        def press_ctrl_c(*args):
            os.kill(os.getpid(), signal.SIGINT)
        bpy.app.handlers.render_pre.append(press_ctrl_c)
        sys.exit(cli.main(["render", sys.argv[1], "-o", sys.argv[2], "--size", "16"]))
    """)
    out = tmp_path / "r.png"
    result = subprocess.run([sys.executable, "-c", code, str(tmp_path / "b.exr"), str(out)], capture_output=True,
                            text=True, timeout=120, env={**ENV, "TMPDIR": str(tmp_path)})
    assert result.returncode == 130, result.stderr
    assert result.stderr.splitlines()[-1] == "brdfslices: interrupted"
    assert "Traceback" not in result.stderr and "wrote" not in result.stderr
    assert sorted(os.listdir(tmp_path)) == ["b.exr"]


def test_a_nan_in_a_csv_says_what_a_user_can_do(tmp_path, capsys):
    """The error told a command-line or Blender user to 'read with on_nan='drop'', which neither can."""
    m = simulate(small_brdf(), plan=None)
    io.write_measurement(tmp_path / "m.csv", m)
    lines = (tmp_path / "m.csv").read_text().splitlines()
    k = next(i for i, line in enumerate(lines) if line.startswith("axial,"))
    lines[k] = ",".join(lines[k].split(",")[:4] + ["nan"] * (len(lines[k].split(",")) - 4))
    (tmp_path / "m.csv").write_text("\n".join(lines) + "\n")
    assert cli.main(["reconstruct", str(tmp_path / "m.csv"), "-o", str(tmp_path / "r.bin")]) == 1
    err = capsys.readouterr().err
    assert f"line {k + 1}" in err and "fix or remove that sample" in err and not (tmp_path / "r.bin").exists()


@pytest.mark.parametrize("command, source", [("reconstruct", "m.exr"), ("simulate", "b.bin"), ("bake", "b.exr"),
                                             ("reference-render", "b.exr")])
def test_an_output_over_the_input_is_refused(tmp_path, capsys, command, source):
    """``reconstruct m.exr -o m.exr`` replaced the lab's measurement by its reconstruction (and
    ``simulate b.bin -o b.bin`` the reference by a measurement)."""
    brdf = small_brdf()
    io.write_brdf(tmp_path / "b.bin", brdf)
    io.write_brdf(tmp_path / "b.exr", brdf)
    io.write_measurement(tmp_path / "m.exr", simulate(brdf))
    before = (tmp_path / source).read_bytes()
    os.symlink(tmp_path / source, tmp_path / f"link{os.path.splitext(source)[1]}")
    for output in (source, f"link{os.path.splitext(source)[1]}"):
        assert cli.main([command, str(tmp_path / source), "-o", str(tmp_path / output)]) == 1
        assert "the output is the input file; write to another name" in capsys.readouterr().err
    assert (tmp_path / source).read_bytes() == before


def test_a_measurement_is_not_written_as_a_bin(tmp_path, capsys):
    """``simulate REF -o meas.bin`` wrote the EXR measurement format under the UTIA BRDF's extension."""
    io.write_brdf(tmp_path / "b.exr", small_brdf())
    assert cli.main(["simulate", str(tmp_path / "b.exr"), "-o", str(tmp_path / "m.bin")]) == 1
    assert "a .bin file is a UTIA BRDF; write the measurement as .exr or .csv" in capsys.readouterr().err
    assert sorted(os.listdir(tmp_path)) == ["b.exr"]


def test_a_csv_slice_off_the_theta_axis_names_its_line(tmp_path, capsys):
    """The error named no line (docs/measurement-format.md promises one) and showed a numpy list
    ``[np.float64(0.0), ...]``."""
    text = "# alpha = 180\n# beta = 180\nkind,theta_i,theta_v,phi_v,Y\naxial,15,30,0,1\naxial,20,30,5,0.5\n"
    (tmp_path / "m.csv").write_text(text)
    assert cli.main(["reconstruct", str(tmp_path / "m.csv"), "-o", str(tmp_path / "r.exr")]) == 1
    err = capsys.readouterr().err
    assert ("line 5: axial slice (θi 20°, θv 30°): 20° is not on the reconstruction grid's θ axis "
            "(0.0 15.0 30.0 45.0 60.0 75.0; '# theta = ...' sets it)") in err
    assert "np.float64" not in err


@pytest.mark.parametrize("grid, why", [("15:7:75", "PHI_STEP must divide 360"),
                                       ("10:7.5:75", "THETA_MAX must be a multiple of THETA_STEP")])
def test_plan_refuses_a_grid_it_would_round(capsys, grid, why):
    """``plan --grid 15:7:75`` ran for a minute on φ steps of 7.06° without a word."""
    assert cli.main(["plan", "--grid", grid, "--sets", "demo"]) == 1
    assert f"--grid: {why}, got {grid!r}" in capsys.readouterr().err


def test_an_ordinary_exr_is_not_called_a_full_brdf(tmp_path, capsys):
    """``reconstruct city.exr`` (an HDRI) said 'this is a full tabulated BRDF, not a slice measurement'."""
    write_exr(tmp_path / "sky.exr", {c: np.ones((8, 16), np.float32) for c in "RGB"})
    assert cli.main(["reconstruct", str(tmp_path / "sky.exr"), "-o", str(tmp_path / "r.bin")]) == 1
    err = capsys.readouterr().err
    assert "sky.exr: this EXR is neither a slice measurement (no brdfSlices.format attribute) nor a full BRDF " \
           "mosaic (mosaic is 16 × 8 pixels" in err
    io.write_brdf(tmp_path / "b.exr", small_brdf())
    assert cli.main(["reconstruct", str(tmp_path / "b.exr"), "-o", str(tmp_path / "r.bin")]) == 1
    assert "b.exr: this is a full tabulated BRDF, not a slice measurement" in capsys.readouterr().err


@pytest.mark.blender
@pytest.mark.parametrize("command, output", [("bake", "lut.exr"), ("render", "r.png"), ("material", "m.blend"),
                                             ("reference-render", "r.png")])
def test_channels_no_lookup_texture_holds_are_refused_naming_the_file(tmp_path, capsys, command, output):
    """A two-channel measurement was reconstructed, then refused by 'the LUT holds 1 or 3 channels;
    BRDF ... has 2' (no file named); reference-render wrote a PNG with an RGB header over two channels."""
    text = "# alpha = 180\n# beta = 180\nkind,theta_i,theta_v,phi_v,A,B\naxial,15,30,0,1,2\naxial,15,30,90,1,2\n"
    (tmp_path / "two.csv").write_text(text)
    assert cli.main([command, str(tmp_path / "two.csv"), "-o", str(tmp_path / output)]) == 1
    assert f"{tmp_path / 'two.csv'}: 2 value channels (A, B): lookup textures, Blender materials and renders " \
           "need 1 or 3 (grey or RGB)" in capsys.readouterr().err
    assert sorted(os.listdir(tmp_path)) == ["two.csv"]


def test_an_exr_slice_off_the_theta_axis_names_its_row(tmp_path, capsys):
    io.write_measurement(tmp_path / "m.exr", simulate(small_brdf()))
    channels, header = read_exr(tmp_path / "m.exr")
    custom = {k: v for k, v in header.items() if k.startswith("brdfSlices.")}
    custom["brdfSlices.theta"] = "0 15 30"  # the slices at 45..75° are off it
    write_exr(tmp_path / "m.exr", channels, custom)
    assert cli.main(["reconstruct", str(tmp_path / "m.exr"), "-o", str(tmp_path / "r.bin")]) == 1
    err = capsys.readouterr().err
    assert "° is not on the reconstruction grid's θ axis (0.0 15.0 30.0; the brdfSlices.theta attribute sets " \
           "it)" in err and ": row " in err and "np.float64" not in err


@pytest.mark.parametrize("command", ["render", "reference-render"])
@pytest.mark.parametrize("option, value, why", [("--env-strength", "nan", "--env-strength must be a finite number ≥ 0"),
                                                ("--env-strength", "-1", "--env-strength must be a finite number ≥ 0"),
                                                ("--tangent-rotation", "inf", "--tangent-rotation must be a finite"),
                                                ("--env-lights", "0", "--env-lights must be at least 1")])
def test_scene_options_out_of_range_are_refused(tmp_path, capsys, command, option, value, why):
    """--env-strength nan or --tangent-rotation inf rendered a black picture with a numpy warning."""
    io.write_brdf(tmp_path / "b.exr", small_brdf())
    assert cli.main([command, str(tmp_path / "b.exr"), "-o", str(tmp_path / "r.png"), "--size", "8", option,
                     value]) == 1
    assert why in capsys.readouterr().err
    assert sorted(os.listdir(tmp_path)) == ["b.exr"]


@pytest.mark.blender
@pytest.mark.parametrize("command, output", [("material", "m.blend"), ("library", "lib")])
def test_a_rotation_that_is_not_an_angle_is_refused(tmp_path, capsys, command, output):
    """``material --rotation nan`` saved a black material; ``library --rotation inf`` wrote its NaN
    into the manifest."""
    io.write_measurement(tmp_path / "m.exr", simulate(small_brdf()))
    args = [command, str(tmp_path / "m.exr"), "-o", str(tmp_path / output), "--rotation", "nan"]
    assert cli.main(args + (["--no-progress"] if command == "library" else [])) == 1
    assert "--rotation must be a finite angle (degrees), got nan" in capsys.readouterr().err
    assert sorted(os.listdir(tmp_path)) == ["m.exr"]
