"""The trusted verifier imports no solver and no plotting, checked in fresh interpreters."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parent.parent / "src" / "lurecert"
FORBIDDEN = ("cvxpy", "clarabel", "matplotlib", "hypothesis", "typst", "control", "dask")


def _loaded_after(code: str) -> list[str]:
    probe = (f"{code}\nimport sys\n"
             f"print(' '.join(m for m in {FORBIDDEN!r} if m in sys.modules))")
    p = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True,
                       timeout=120, check=True)
    return p.stdout.split()


@pytest.mark.parametrize("code", [
    "import lurecert.verify",
    "import lurecert",
    "import lurecert.trusted.kyp, lurecert.trusted.zames_falb, lurecert.registry",
    "from lurecert.cli import app",
    "import lurecert.verify as v; import json, pathlib; "
    "[v.verify_certificate(v.load_certificate(p)) for p in "
    "sorted(pathlib.Path('certificates').glob('*.json'))]",
    # --case rebuilds the loop (design, assembly) without the solver, except for a robust
    # box, whose parametrisation lives with the robust search (docs/forgery.md)
    "import lurecert; assert lurecert.verify('certificates/irb2000_joint1-popov.json', "
    "case='cases/irb2000_joint1.toml').passed",
])
def test_trusted_path_loads_no_solver(code: str, monkeypatch: pytest.MonkeyPatch):
    monkeypatch.chdir(SRC.parent.parent)
    assert _loaded_after(code) == []


def _imports(path: Path) -> set[str]:
    tree = ast.parse(path.read_text())
    out: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module:
            out.add(node.module)
    return out


@pytest.mark.parametrize("path", sorted((SRC / "trusted").glob("*.py")) + [
    SRC / "verify.py", SRC / "registry.py", SRC / "exact.py", SRC / "criteria" / "base.py"])
def test_trusted_modules_never_import_solver_code(path: Path):
    # statically too: not even inside functions
    bad = {m for m in _imports(path)
           if m.split(".")[0] in FORBIDDEN
           or (m.startswith("lurecert.criteria") and m != "lurecert.criteria.base")
           or m.startswith("lurecert.report") or m in ("lurecert.pipeline", "lurecert.plots")}
    assert not bad, f"{path.name} imports {sorted(bad)}"


#: The case machinery (design, assembly, the robust search): ``verify --case`` rebuilds a
#: case with it in :mod:`lurecert.rebuild`, outside the kernel, which sees only the plain
#: exact :class:`lurecert.trusted.reference.CaseReference`.
CASE_MACHINERY = ("lurecert.lure", "lurecert.case", "lurecert.design", "lurecert.rebuild",
                  "lurecert.robust", "lurecert.uncertainty", "lurecert.orbit",
                  "lurecert.plant", "lurecert.pipeline", "lurecert.matfile")


@pytest.mark.parametrize("path", sorted((SRC / "trusted").glob("*.py")) + [
    SRC / "verify.py", SRC / "registry.py", SRC / "exact.py"])
def test_kernel_never_imports_the_case_machinery(path: Path):
    bad = {m for m in _imports(path) if m in CASE_MACHINERY}
    assert not bad, f"{path.name} imports {sorted(bad)}"


def test_verifying_loads_no_case_machinery(monkeypatch: pytest.MonkeyPatch):
    monkeypatch.chdir(SRC.parent.parent)
    probe = ("import lurecert.verify as v, pathlib, sys\n"
             "[v.verify_certificate(v.load_certificate(p)) for p in "
             "sorted(pathlib.Path('certificates').glob('*.json'))]\n"
             f"print(' '.join(m for m in {CASE_MACHINERY!r} if m in sys.modules))")
    p = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True,
                       timeout=120, check=True)
    assert p.stdout.split() == []
