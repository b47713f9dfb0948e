"""Default values shared by the library and the command line (no heavy imports).

The CLI shows them in ``--help`` without importing the modules that use them.
"""

#: Random examples of a property campaign (``lurecert check``, ``lurecert report``).
DEFAULT_EXAMPLES = 100
#: Relative tail deviation below which a simulated contact counts as converged.
TAIL_TOLERANCE = 1e-3
#: Relative resolution of the falsification bisection.
DEFAULT_RTOL = 1e-3
