"""Every bad argument is one line on stderr that names it, with the documented exit code.

Exit 2: command-line usage (unknown command or option, missing argument, an option value of
the wrong type, out of range or not one of its choices). Exit 1: bad input (a file that is
missing, a directory, unreadable or malformed; an output whose directory does not exist).
The line never shows Python internals: no class names (``ValueError:``), no ``[Errno 17]``,
no ``np.float64(...)``, no traceback, no rich boxes.

The table runs :func:`lurecert.cli.main`, the console script itself (not typer's test
runner, which formats usage errors its own way).
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from lurecert.cli import main
from lurecert.cli._common import guarded, one_line, os_error_text

ROOT = Path(__file__).resolve().parent.parent
PAPER = str(ROOT / "cases" / "irb2000_joint1.toml")
KP5 = str(ROOT / "cases" / "irb2000_kp5.toml")
THIRD = str(ROOT / "cases" / "third_order.toml")
POPOV_CERT = str(ROOT / "certificates" / "irb2000_joint1-popov.json")

INTERNALS = re.compile(r"np\.|Errno|\b[A-Z][A-Za-z]*(Error|Exception):|Traceback|[╭│╰]")


def run(capsys, argv: list[str]) -> tuple[int, str, str]:
    with pytest.raises(SystemExit) as exc:
        main(argv)
    out = capsys.readouterr()
    return int(exc.value.code), out.out, out.err


# (argv, exit code, text the line must contain); {tmp} is a temporary directory
CASES = [
    (["certify", str(ROOT / "cases")], 1, "is a directory"),
    (["certify", "{tmp}/missing.toml"], 1, "missing.toml"),
    (["certify", PAPER, "--criterion", "circel"], 2, "--criterion"),
    (["certify", PAPER, "--bogus"], 2, "--bogus"),
    (["certify"], 2, "case"),
    (["nonsense"], 2, "nonsense"),
    (["check", PAPER, "--examples", "0"], 2, "--examples"),
    (["check", PAPER, "--stiffness-range", "5", "1"], 2, "--stiffness-range"),
    (["report", PAPER, "--examples", "-1"], 2, "--examples"),
    (["report", PAPER, "--format", "docx"], 2, "--format"),
    (["simulate", PAPER, "--plot", "{tmp}/out.gif"], 2, "--plot"),
    (["simulate", PAPER, "--stiffness", "abc"], 2, "--stiffness"),
    (["simulate", PAPER, "--plot", "{tmp}/no/such/dir/p.png"], 1, "--plot"),
    (["simulate", PAPER, "--csv", "{tmp}/no/such/dir/t.csv"], 1, "--csv"),
    (["plot", THIRD, "--popov", "{tmp}/no/such/dir/p.png", "--no-certify"], 1, "--popov"),
    (["plot", THIRD, "--nyquist", "{tmp}/n.jpeg", "--no-certify"], 2, "--nyquist"),
    (["falsify", THIRD], 1, "impedance"),
    (["verify", "{tmp}/missing.json"], 1, "missing.json"),
    (["certify", THIRD, "--out", "{tmp}/a-file.txt"], 1, "--out"),
    (["certify", THIRD, "--out", "{tmp}/a-file.txt/sub"], 1, "a-file.txt/sub"),
]


@pytest.mark.parametrize("argv,code,names", CASES,
                         ids=[f"{i}-{c[0][0]}-{c[2]}" for i, c in enumerate(CASES)])
def test_error_paths(capsys, tmp_path, argv, code, names):
    (tmp_path / "a-file.txt").write_text("not a directory\n")
    argv = [a.replace("{tmp}", str(tmp_path)) for a in argv]
    got, out, err = run(capsys, argv)
    assert got == code, (argv, got, err)
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1, err
    assert lines[0].startswith("lurecert: error: "), err
    assert names in lines[0], err
    assert not INTERNALS.search(lines[0]), err
    # nothing was created on the way: no directory tree, no output file
    assert not (tmp_path / "no").exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a-file.txt"]


def test_certificate_for_another_case_is_one_fail_line(capsys):
    code, out, err = run(capsys, ["verify", POPOV_CERT, "--case", KP5])
    assert code == 3 and not err
    (line,) = out.splitlines()
    assert line.startswith("FAIL ") and "another system" in line
    assert not INTERNALS.search(line), line


def test_help_and_version_still_exit_0(capsys):
    code, out, _ = run(capsys, ["--version"])
    assert code == 0 and out.startswith("lurecert ")
    code, out, _ = run(capsys, ["verify", "--help"])
    assert code == 0 and "CERT" in out


def test_guarded_never_prints_class_names(capsys):
    import typer

    def boom(exc: BaseException):
        @guarded
        def f() -> None:
            raise exc
        with pytest.raises(typer.Exit) as e:
            f()
        return e.value.exit_code, capsys.readouterr().err.strip()

    code, err = boom(FileExistsError(17, "File exists", "out/c.json"))
    assert code == 1 and err == "lurecert: error: out/c.json: file exists"
    code, err = boom(ValueError("--plot='x.gif' must end in .png, .pdf or .svg"))
    assert err == "lurecert: error: --plot='x.gif' must end in .png, .pdf or .svg"
    code, err = boom(KeyError("A"))
    assert code == 1 and "internal error" in err and not INTERNALS.search(err)
    # Ctrl-C: typer alone would exit 130 without a word
    code, err = boom(KeyboardInterrupt())
    assert code == 130 and err == "lurecert: error: interrupted"
    import numpy as np

    assert one_line(f"k = {np.float64(55.5)!r}") == "k = 55.5"
    assert os_error_text(NotADirectoryError(20, "Not a directory", "a/b")) == "a/b: not a directory"
