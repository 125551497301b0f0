"""Nothing from a data file is executed (issue 7): a scan of every Python file of the project.

- ``np.load`` / ``numpy.load`` only with ``allow_pickle=False``;
- no ``pickle``, ``marshal``, ``shelve``, ``dill`` or ``yaml`` imports (they can run code from data);
- no ``eval`` / ``exec`` calls.
"""

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
SKIP = {".venv", "wheels", "out", ".git", "build", "dist"}
REPORTED = {
    # path -> problems reported to the file's owner (numpy's default is already allow_pickle=False,
    # but the rule is to say so explicitly); the test fails again on anything new.
    "benchmarks/render_bench.py": ["calls np.load without allow_pickle=False"],
}
UNSAFE_MODULES = {"pickle", "cPickle", "marshal", "shelve", "dill", "yaml", "cloudpickle", "joblib"}


def _python_files():
    for path in sorted(ROOT.rglob("*.py")):
        if not SKIP.intersection(path.relative_to(ROOT).parts):
            yield path


def _problems(path):
    tree = ast.parse(path.read_text(encoding="utf-8"), str(path))
    out = []
    for node in ast.walk(tree):
        where = f"{path.relative_to(ROOT)}:{getattr(node, 'lineno', '?')}"
        if isinstance(node, ast.Import):
            out += [f"{where} imports {a.name}" for a in node.names if a.name.split(".")[0] in UNSAFE_MODULES]
        elif isinstance(node, ast.ImportFrom) and (node.module or "").split(".")[0] in UNSAFE_MODULES:
            out.append(f"{where} imports from {node.module}")
        elif isinstance(node, ast.Call):
            func = node.func
            if isinstance(func, ast.Name) and func.id in ("eval", "exec"):
                out.append(f"{where} calls {func.id}()")
            if isinstance(func, ast.Attribute) and func.attr == "load" and isinstance(func.value, ast.Name) \
                    and func.value.id in ("np", "numpy"):
                safe = any(k.arg == "allow_pickle" and isinstance(k.value, ast.Constant) and k.value.value is False
                           for k in node.keywords)
                if not safe:
                    out.append(f"{where} calls {func.value.id}.load without allow_pickle=False")
    return out


def test_the_scan_finds_what_it_looks_for(tmp_path, monkeypatch):
    bad = tmp_path / "bad.py"
    bad.write_text("import pickle\nimport numpy as np\nnp.load('x.npy')\neval('1')\n"
                   "np.load('y.npz', allow_pickle=False)\n")
    monkeypatch.setattr(__import__(__name__), "ROOT", tmp_path)
    assert len(_problems(bad)) == 3


@pytest.mark.parametrize("path", list(_python_files()), ids=lambda p: str(p.relative_to(ROOT)))
def test_no_code_runs_from_data(path):
    problems = _problems(path)
    known = REPORTED.get(str(path.relative_to(ROOT)), [])
    if problems and all(any(k in p for k in known) for p in problems):
        pytest.xfail(f"reported to the owner: {problems}")
    assert problems == []
