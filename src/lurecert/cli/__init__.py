"""The ``lurecert`` command line.

Exit codes (also in the README):

* 0: certified, all checks passed, or nothing to check;
* 1: bad input (malformed case or certificate file) or a failure to solve;
* 2: command-line usage error;
* 3: not certified / a check failed (``certify``: the case's stiffness is not
  certified; ``verify``: a certificate failed; ``check``: a property was violated).
"""

from __future__ import annotations

import sys

import typer

from lurecert.cli._common import EXIT_ERROR, EXIT_NOT_CERTIFIED, EXIT_OK, EXIT_USAGE, fail

app = typer.Typer(
    name="lurecert",
    help="Proven absolute-stability sectors for Lur'e systems and force-controlled robots.",
    add_completion=False,
    no_args_is_help=True,
    pretty_exceptions_enable=False,
)


def _version(value: bool) -> None:
    if value:
        from lurecert import __version__

        print(f"lurecert {__version__}")
        raise typer.Exit(EXIT_OK)


@app.callback()
def _root(
    version: bool = typer.Option(False, "--version", callback=_version, is_eager=True,
                                 help="Print the version and exit."),
) -> None:
    """Proven absolute-stability sectors for Lur'e systems and force-controlled robots."""


from lurecert.cli import certify as _certify  # noqa: E402,F401  (registers commands)
from lurecert.cli import check as _check  # noqa: E402,F401
from lurecert.cli import falsify as _falsify  # noqa: E402,F401
from lurecert.cli import plot as _plot  # noqa: E402,F401
from lurecert.cli import report as _report  # noqa: E402,F401
from lurecert.cli import robust as _robust  # noqa: E402,F401
from lurecert.cli import simulate as _simulate  # noqa: E402,F401
from lurecert.cli import verify as _verify  # noqa: E402,F401


def main() -> None:
    try:
        app()
    except KeyboardInterrupt:
        fail("interrupted")
    sys.exit(EXIT_OK)


__all__ = ["EXIT_ERROR", "EXIT_NOT_CERTIFIED", "EXIT_OK", "EXIT_USAGE", "app", "main"]
