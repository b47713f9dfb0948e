"""``lurecert sweep``: certify a grid of designs on Dask and draw the design map."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import typer

from lurecert.cli import app
from lurecert.cli._common import (
    EXIT_ERROR,
    EXIT_NOT_CERTIFIED,
    EXIT_OK,
    EXIT_USAGE,
    fail,
    guarded,
    print_json,
)


def _fmt(v: Any) -> str:
    return f"{v:.7g}" if isinstance(v, float) else str(v)


def best_line(row: dict[str, Any], axis_keys: list[str]) -> str:
    """One line naming the best point and its bound."""
    k = row["best_k_max"]
    where = ", ".join(f"{a} = {_fmt(row[a])}" for a in axis_keys)
    kk = "inf (unbounded)" if k is None else f"{k:.7g}"
    return f"best point {row['point']}: {where}: {row['best_criterion']} k_max = {kk}"


@app.command("sweep")
@guarded
def sweep_cmd(
    spec: Path = typer.Argument(..., help="Sweep file (TOML).", dir_okay=False),
    workers: int | None = typer.Option(None, "--workers", "-w", min=1,
                                       help="Processes of a local Dask cluster (default: the cores)."),
    scheduler: str | None = typer.Option(None, "--scheduler",
                                         help="Address of an existing Dask scheduler (tcp://host:port)."),
    out: Path = typer.Option(Path("sweep-results"), "--out", file_okay=False,
                             help="Directory of <name>.jsonl, <name>.csv and <name>.png."),
    resume: bool = typer.Option(False, "--resume", help="Skip the points already in <name>.jsonl."),
    as_json: bool = typer.Option(False, "--json", help="Print one JSON object on stdout."),
) -> None:
    """Certify every point of a sweep; exit 3 if a point failed (its row says why)."""
    if workers is not None and scheduler is not None:
        fail("give either --workers or --scheduler, not both", EXIT_USAGE)
    if scheduler is not None and "://" not in scheduler:
        fail(f"--scheduler={scheduler!r} must be an address like tcp://host:8786", EXIT_USAGE)
    from rich.console import Console
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    from lurecert.explore.sweep import load_sweep, sweep

    s = load_sweep(spec)  # validates the file and, in sweep(), every point before any work
    err = Console(stderr=True)
    with Progress(TextColumn(f"sweeping {s.name}"), BarColumn(), MofNCompleteColumn(),
                  TimeElapsedColumn(), console=err, transient=True) as bar:
        task = bar.add_task("points", total=s.size)
        res = sweep(s, workers=workers, scheduler=scheduler, out=out, resume=resume,
                    progress=lambda done, total: bar.update(task, completed=done))
    axis_keys = [a.key for a in s.axes]
    best = res.best()
    if as_json:
        print_json({
            "sweep": s.name, "spec": str(spec), "case": s.case_path, "criteria": list(s.criteria),
            "axes": {a.key: list(a.values) for a in s.axes}, "points": s.size,
            "finished": len(res.rows), "resumed": res.resumed, "errors": len(res.errors),
            "missing": list(res.missing), "workers": res.workers, "seconds": res.seconds,
            "files": {k: str(v) for k, v in res.files.items()}, "best": best,
            "rows": list(res.rows),
        })
    else:
        con = Console(soft_wrap=True)
        con.print(f"[bold]{s.title}[/bold]  ({spec}, base case {s.case_path})")
        con.print(f"{len(res.rows)} of {s.size} points ({res.resumed} resumed), {len(res.errors)} "
                  f"failed, on {res.workers} workers in {res.seconds:.1f} s")
        for r in res.errors[:5]:
            con.print(f"  point {r['point']} ({', '.join(f'{a} = {_fmt(r[a])}' for a in axis_keys)}): "
                      f"{r['reason']}")
        con.print(best_line(best, axis_keys) if best is not None else "no point was certified")
        for k, v in res.files.items():
            con.print(f"{k}: {v}")
    if res.missing:
        fail(f"{len(res.missing)} points were lost with a worker (first: point {res.missing[0]}); "
             "rerun with --resume", EXIT_ERROR)
    raise typer.Exit(EXIT_NOT_CERTIFIED if res.errors else EXIT_OK)

