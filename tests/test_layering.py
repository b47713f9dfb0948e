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
