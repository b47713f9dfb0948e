"""Default values shared by the library and the command line (no heavy imports).

The CLI shows them in ``--help`` without importing the modules that use them.
"""

#: Random examples of a property campaign (``lurecert check``, ``lurecert report``).
DEFAULT_EXAMPLES = 100
#: Relative tail deviation below which a simulated contact counts as converged.
TAIL_TOLERANCE = 1e-3
#: Relative resolution of the falsification bisection.
DEFAULT_RTOL = 1e-3
#: Sub-box budget of the robust searches of ``lurecert check`` and ``lurecert report`` on a
#: case with an ``[uncertainty]`` table (small: a six-parameter box has 64 vertices per
#: sub-box; ``lurecert robust`` has its own, larger default).
ROBUST_SUB_BOXES = 8
#: Relative tolerance of those searches against the smallest per-plant bound.
ROBUST_TOLERANCE = 0.05
#: Box scales of the report's trade-off curve besides ``rho = 1`` (which the table gives).
ROBUST_RHOS = (0.5,)
