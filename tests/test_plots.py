"""Popov and Nyquist figures: content read back from the line handles, and ``lurecert plot``."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from lurecert.cli import app
from lurecert.frequency import popov_response
from lurecert.model.case import load_case
from lurecert.model.lure import LureSystem, assemble
from lurecert.plots import FrequencyPlot, figure_format, inverse_unit, nyquist_plot, popov_plot

THIRD_ORDER = """
name = "third_order"
[lure]
num = [1]
den = [1, 3, 3, 1]
"""


def third_order() -> LureSystem:
    A = np.array([[-3.0, -3.0, -1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
    return LureSystem(A=A, B=np.array([[1.0], [0.0], [0.0]]), C=np.array([[0.0, 0.0, 1.0]]),
                      D=np.zeros((1, 1)), name="third_order")


def x_at_zero(line) -> float:
    """Abscissa where a straight Line2D crosses y = 0, from its data."""
    (x0, y0), (x1, y1) = np.asarray(line.get_xydata())[[0, -1]]
    if x0 == x1:
        return float(x0)
    return float(x0 - y0 * (x1 - x0) / (y1 - y0))


def slope(line) -> float:
    (x0, y0), (x1, y1) = np.asarray(line.get_xydata())[[0, -1]]
    return float((y1 - y0) / (x1 - x0))


@pytest.fixture(scope="module")
def paper():
    from tests.conftest import PAPER_CASE

    asm = assemble(load_case(PAPER_CASE))
    return asm, popov_response(asm.lure, hurwitz=asm.hurwitz)


def test_popov_line_of_the_third_order_passes_through_minus_one_eighth() -> None:
    resp = popov_response(third_order())
    h = popov_plot(resp)
    assert isinstance(h, FrequencyPlot)
    (line,) = h.lines["popov_line"]
    # Textbook: the Popov sector of 1/(s+1)^3 is [0, 8).
    assert x_at_zero(line) == pytest.approx(-1 / 8, rel=1e-7)
    assert slope(line) == pytest.approx(1 / resp.popov.q, rel=1e-9)
    (pt,) = h.lines["point"]
    assert np.asarray(pt.get_xydata())[0] == pytest.approx([-1 / 8, 0.0], abs=1e-9)
    (crit,) = h.lines["critical"]
    # The critical point is the phase crossover G(j sqrt 3) = -1/8 on the Popov curve.
    assert np.asarray(crit.get_xydata())[0] == pytest.approx([-1 / 8, 0.0], abs=1e-6)


def test_popov_curve_is_re_g_and_w_im_g_and_right_of_the_line(paper) -> None:
    asm, resp = paper
    h = resp.plot()
    (curve,) = h.lines["curve"]
    xy = np.asarray(curve.get_xydata())
    w = np.asarray(resp.omega)
    G = asm.lure.transfer(1j * w)  # an independent evaluation
    np.testing.assert_allclose(xy[:, 0], G.real, rtol=1e-9, atol=1e-15)
    np.testing.assert_allclose(xy[:, 1], w * G.imag, rtol=1e-9, atol=1e-15)
    (line,) = h.lines["popov_line"]
    k = 1.0 / -x_at_zero(line)
    assert k == pytest.approx(209.31, abs=0.01)  # the paper case's Popov k_max
    q = 1.0 / slope(line)
    assert q == pytest.approx(0.0253, rel=5e-3)
    # Every drawn curve point lies on the stable side x - q y >= -1/k (touching at w_c).
    margin = xy[:, 0] - q * xy[:, 1] + 1.0 / k
    assert margin.min() >= -1e-9 * np.ptp(xy[:, 0])
    assert margin.min() <= 1e-6 * np.ptp(xy[:, 0])
    ax = h.axes
    assert "rad/N" in ax.get_xlabel() and "rad/s" in ax.get_ylabel()


def test_certified_line_and_limits_of_q() -> None:
    resp = popov_response(third_order())
    vertical = popov_plot(resp, k=4.0, q=0.0, certified=True)
    (line,) = vertical.lines["popov_line"]
    xs = np.asarray(line.get_xdata())
    assert np.all(xs == -0.25)
    assert "certified" in line.get_label()
    flat = popov_plot(resp, k=8.0, q=math.inf)
    (line,) = flat.lines["popov_line"]
    assert np.all(np.asarray(line.get_ydata()) == 0.0)
    with pytest.raises(ValueError, match="k="):
        popov_plot(resp, k=-1.0)


def test_nyquist_circle_line_and_hurwitz_point() -> None:
    resp = popov_response(third_order())
    h = nyquist_plot(resp)
    (line,) = h.lines["circle_line"]
    assert x_at_zero(line) == pytest.approx(-1 / 4, rel=1e-7)  # circle k_max = 4
    (hp,) = h.lines["hurwitz_point"]
    assert np.asarray(hp.get_xydata())[0] == pytest.approx([-1 / 8, 0.0], rel=1e-7)
    (curve,) = h.lines["curve"]
    (mirror,) = h.lines["mirror"]
    np.testing.assert_array_equal(np.asarray(curve.get_ydata()),
                                  -np.asarray(mirror.get_ydata()))
    assert h.axes.get_ylabel().startswith(r"$\mathrm{Im}")


def test_units_and_formats() -> None:
    assert inverse_unit("N/rad") == "rad/N"
    assert inverse_unit("") == ""
    assert inverse_unit("Nm") == "1/(Nm)"
    assert figure_format("a/b.PNG") == "png"
    with pytest.raises(ValueError, match=r"\.png, \.svg or \.pdf"):
        figure_format("x.jpg")


# ---------------------------------------------------------------------------
# lurecert plot
# ---------------------------------------------------------------------------

MAGIC = {".png": b"\x89PNG", ".pdf": b"%PDF", ".svg": b"<?xml"}


@pytest.mark.parametrize("ext", [".png", ".svg", ".pdf"])
def test_cli_writes_each_format(tmp_path: Path, write_case, ext: str) -> None:
    case = write_case(THIRD_ORDER)
    pp, nq = tmp_path / f"popov{ext}", tmp_path / f"nyq{ext}"
    r = CliRunner().invoke(app, ["plot", str(case), "--popov", str(pp), "--nyquist", str(nq),
                                 "--no-certify"])
    assert r.exit_code == 0, r.output
    for p in (pp, nq):
        assert p.read_bytes().startswith(MAGIC[ext])
    assert not list(tmp_path.glob(".*.tmp"))


def test_cli_certified_lines_on_the_paper_case(tmp_path: Path, paper_case_path: Path) -> None:
    out = tmp_path / "fig2.svg"
    r = CliRunner().invoke(app, ["plot", str(paper_case_path), "--popov", str(out)])
    assert r.exit_code == 0, r.output
    assert "popov: frequency-domain k_max 209.31" in r.output and "agrees" in r.output
    assert "certified" in out.read_text()


def test_cli_bad_extension_writes_nothing(tmp_path: Path, write_case) -> None:
    case = write_case(THIRD_ORDER)
    good, bad = tmp_path / "p.png", tmp_path / "n.jpeg"
    r = CliRunner().invoke(app, ["plot", str(case), "--popov", str(good), "--nyquist", str(bad)])
    assert r.exit_code == 2  # an option value not among its choices: usage
    assert "--nyquist" in r.output and ".jpeg" in r.output
    assert len(r.output.strip().splitlines()) == 1
    assert not good.exists() and not bad.exists()


def test_cli_usage_and_input_errors(tmp_path: Path, write_case) -> None:
    case = write_case(THIRD_ORDER)
    r = CliRunner().invoke(app, ["plot", str(case)])
    assert r.exit_code == 2 and "--popov" in r.output
    broken = write_case('name = "x"\n[lure]\nnum = [1]\nden = [1, -1]\n', name="unstable.toml")
    out = tmp_path / "p.png"
    r = CliRunner().invoke(app, ["plot", str(broken), "--popov", str(out)])
    assert r.exit_code == 1 and "unstable" in r.output
    assert "Traceback" not in r.output and not out.exists()


def test_unbounded_sector_draws_no_line() -> None:
    first = LureSystem(A=-np.ones((1, 1)), B=np.ones((1, 1)), C=np.ones((1, 1)),
                       D=np.zeros((1, 1)))
    resp = popov_response(first)
    assert resp.popov.unbounded and resp.circle.unbounded
    h = popov_plot(resp)
    assert "popov_line" not in h.lines and "critical" not in h.lines
    n = nyquist_plot(resp)
    assert "circle_line" not in n.lines and "hurwitz_point" not in n.lines
