"""``lurecert report``."""

from __future__ import annotations

from pathlib import Path

import typer

from lurecert import registry
from lurecert._util import parse_choices
from lurecert.case import load_case
from lurecert.cli import app
from lurecert.cli._common import EXIT_ERROR, EXIT_NOT_CERTIFIED, EXIT_OK, guarded
from lurecert.defaults import DEFAULT_EXAMPLES
from lurecert.errors import LurecertError, StageError


def _criteria_option(value: str | None) -> tuple[str, ...] | None:
    if value is None:
        return None
    try:
        return parse_choices(value, registry.criterion_names(), name="criterion")
    except ValueError as exc:
        raise typer.BadParameter(str(exc)) from None


def _formats_option(value: str) -> tuple[str, ...]:
    from lurecert.report.writer import parse_formats

    try:
        return parse_formats(value)
    except ValueError as exc:
        raise typer.BadParameter(str(exc)) from None


@app.command()
@guarded
def report(
    case: Path = typer.Argument(..., help="Case file (TOML).", dir_okay=False),
    out: Path = typer.Option(Path("reports"), "--out", help="Report directory."),
    formats: str = typer.Option("html,pdf", "--format", "-f", callback=_formats_option,
                                help="Comma-separated formats: html, pdf."),
    examples: int = typer.Option(DEFAULT_EXAMPLES, "--examples", min=0,
                                 help="Random examples of the property campaign."),
    criterion: str | None = typer.Option(
        None, "--criterion", "-c", callback=_criteria_option,
        help="Comma-separated criteria (default: every registered criterion)."),
    certificates: Path | None = typer.Option(
        None, "--certificates", help="Also write the verified certificates to this directory."),
) -> None:
    """Write a self-contained HTML page and a typeset PDF about CASE; print their paths."""
    from lurecert.report.writer import write_report

    try:
        c = load_case(case)
    except LurecertError as exc:
        raise StageError("load case", str(exc)) from exc
    res = write_report(c, out=out, formats=formats,  # type: ignore[arg-type]
                       criteria=criterion,  # type: ignore[arg-type]
                       examples=examples, certificate_dir=certificates)
    for p in (*res.reports, *res.certificates):
        print(p)
    if res.data.certify.solve_failed:
        raise typer.Exit(EXIT_ERROR)
    campaign = res.data.campaign
    if res.data.certified is False or (campaign is not None and not campaign.passed):
        raise typer.Exit(EXIT_NOT_CERTIFIED)
    raise typer.Exit(EXIT_OK)
