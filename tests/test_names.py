"""core.names.safe_filename with crafted and random names (issue 7: names from files are not paths)."""

import os
import random

import pytest

from brdf_slices.core.names import MAX_NAME_BYTES, safe_filename

RESERVED = {"CON", "PRN", "AUX", "NUL", *(f"COM{i}" for i in range(1, 10)), *(f"LPT{i}" for i in range(1, 10))}


def check_safe(result):
    assert result and isinstance(result, str)
    assert "/" not in result and "\\" not in result and "\0" not in result
    assert ".." not in result
    assert not result.startswith((".", " ")) and not result.endswith((".", " "))
    assert all(ord(c) >= 32 and c not in '<>:"|?*' for c in result)
    assert len(result.encode("utf-8")) <= MAX_NAME_BYTES
    assert result.split(".")[0].upper() not in RESERVED
    assert os.path.basename(result) == result


@pytest.mark.parametrize("name, expected", [
    ("../../etc/passwd", "etc_passwd"),
    ("..\\..\\Windows\\System32", "Windows_System32"),
    ("/absolute/path", "absolute_path"),
    ("C:\\evil", "C_evil"),
    ("CON", "_CON"),
    ("con.exr", "_con.exr"),
    ("Lpt1", "_Lpt1"),
    ("COM9.tar.gz", "_COM9.tar.gz"),
    ("CONSOLE", "CONSOLE"),
    ("a\0b", "a_b"),
    ("line\nbreak\ttab", "line break tab"),
    ("\u202eexe.fdp", "exe.fdp"),           # right-to-left override removed
    ("zero\u200bwidth", "zero_width"),
    ("Ünïcödé 材料 ткань", "Ünïcödé 材料 ткань"),
    ("e\u0301", "\u00e9"),                   # NFC
    ("velvet (red)", "velvet (red)"),
    ("name.", "name"),
    ("  padded  ", "padded"),
    (".hidden", "hidden"),
    ("a:b*c?d\"e<f>g|h", "a_b_c_d_e_f_g_h"),
])
def test_crafted_names(name, expected):
    result = safe_filename(name, "fallback")
    assert result == expected
    check_safe(result)


@pytest.mark.parametrize("name", ["", "..", ".", "/", "\\", "\0\0", "   ", "___", None, "\u202e", "...."])
def test_nothing_usable_gives_the_fallback(name):
    assert safe_filename(name, "material") == "material"
    assert safe_filename(name, "../") == "brdf"   # a bad fallback is cleaned too


def test_long_names_are_cut_on_character_boundaries():
    for name in ("x" * 1000, "é" * 300, "材" * 200, "a" + "\U0001F600" * 100):
        result = safe_filename(name)
        check_safe(result)
        result.encode("utf-8").decode("utf-8")
        assert name.startswith(result[:10])


def test_random_names_stay_inside_the_folder(tmp_path):
    rng = random.Random(7)
    alphabet = [chr(c) for c in range(0, 0x80)] + list("éü材\u202e\u200b\U0001F600\ud800") + ["..", "/", "\\"]
    for _ in range(2000):
        name = "".join(rng.choice(alphabet) for _ in range(rng.randint(0, 40)))
        result = safe_filename(name, "fallback")
        check_safe(result)
        target = (tmp_path / result).resolve()
        assert target.parent == tmp_path.resolve()
    # every result can really be created (on this system)
    for i in range(200):
        name = "".join(rng.choice(alphabet) for _ in range(rng.randint(0, 40)))
        path = tmp_path / (safe_filename(name, "fallback") + f".{i}.exr")
        path.write_bytes(b"")
        assert path.parent == tmp_path
