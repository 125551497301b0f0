"""Nothing touches the network, and OSL source comes only from the package (issue 7)."""

import os
import re
import subprocess
import sys
import types

import pytest

from brdf_slices.core.errors import BRDFSlicesError

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SHIPPED = ("core", "operators", "shading", "commands", "scripts")
NETWORK = re.compile(r"^\s*(import|from)\s+(socket|urllib|http|requests|ftplib|smtplib|xmlrpc|urllib3)\b", re.M)


def shipped_sources():
    yield os.path.join(ROOT, "__init__.py")
    yield os.path.join(ROOT, "cli.py")
    for top in SHIPPED:
        for folder, _, files in os.walk(os.path.join(ROOT, top)):
            for f in files:
                if f.endswith(".py"):
                    yield os.path.join(folder, f)


def test_shipped_code_imports_no_network_module():
    offenders = [p for p in shipped_sources() if NETWORK.search(open(p, encoding="utf-8").read())]
    assert offenders == []


def test_the_build_download_respects_blenders_online_access(tmp_path, monkeypatch):
    from brdf_slices.operators import commands
    calls = []
    monkeypatch.setattr(subprocess, "run", lambda *a, **k: calls.append(a))
    app = types.SimpleNamespace(online_access=False, binary_path="/opt/blender/blender")
    monkeypatch.setitem(sys.modules, "bpy", types.SimpleNamespace(app=app))
    with pytest.raises(BRDFSlicesError, match="online access is disabled"):
        commands.fetch_wheels(str(tmp_path / "wheels"))
    assert calls == [] and not (tmp_path / "wheels").exists()
    app.online_access = True
    commands.check_online_access()
    app.online_access, app.binary_path = False, ""      # bpy as a module: no preferences to respect
    commands.check_online_access()


TAMPERED = r"""
import bpy, json, os, sys
bpy.utils.expose_bundled_modules()
text = bpy.data.texts.new("brdf_lut.osl")
text.from_string('shader evil() { printf("from a stranger"); }')
from brdf_slices.shading import osl
script = osl.script_text()
source = open(osl.OSL_PATH, encoding="utf-8").read()
print(json.dumps({"same": script.as_string() == source, "name": script.name,
                  "in_package": os.path.realpath(osl.OSL_PATH) == os.path.join(sys.argv[1], "shading", "brdf_lut.osl")}))
"""


def test_osl_source_comes_only_from_the_package(tmp_path):
    env = dict(os.environ, BLENDER_USER_RESOURCES=str(tmp_path / "u"), XDG_CACHE_HOME=str(tmp_path / "c"),
               TMPDIR=str(tmp_path))
    proc = subprocess.run([sys.executable, "-c", TAMPERED, os.path.realpath(ROOT)], capture_output=True, text=True,
                          env=env, timeout=300)
    assert proc.returncode == 0, proc.stderr
    import json
    result = json.loads(proc.stdout.strip().splitlines()[-1])
    assert result == {"same": True, "name": "brdf_lut.osl", "in_package": True}
