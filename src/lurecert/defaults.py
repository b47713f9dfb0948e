"""Default values shared by the library and the command line (no heavy imports).

The CLI shows them in ``--help`` without importing the modules that use them.
"""

#: Random examples of a property campaign (``lurecert check``, ``lurecert report``).
DEFAULT_EXAMPLES = 100
#: Relative tail deviation below which a simulated contact counts as converged.
TAIL_TOLERANCE = 1e-3
#: Relative resolution of the falsification bisection.
DEFAULT_RTOL = 1e-3
#: Largest sub-box budget of the robust searches of ``lurecert check`` and ``lurecert
#: report`` on a case with an ``[uncertainty]`` table (``lurecert robust`` has its own,
#: larger default). By default the budget shrinks with the number of parameters ``p``
#: (:func:`robust_sub_boxes`): a sub-box costs ``2^p`` vertex LMIs.
ROBUST_SUB_BOXES = 8
#: Default ``box_scale`` search of those commands only up to this many parameters (each
#: attempt partitions the whole box; on six parameters that takes many minutes).
ROBUST_BOX_SCALE_PARAMETERS = 3
#: Relative tolerance of those searches against the smallest per-plant bound.
ROBUST_TOLERANCE = 0.05
#: Box scales of the report's trade-off curve besides ``rho = 1`` (which the table gives).
ROBUST_RHOS = (0.25, 0.5)


def robust_sub_boxes(parameters: int) -> int:
    """The default sub-box budget for a box of ``parameters`` parameters: ``ROBUST_SUB_BOXES``
    up to four parameters, then halved per parameter (a vertex budget of 128), at least 2."""
    return max(2, min(ROBUST_SUB_BOXES, 128 // 2 ** max(parameters, 0)))


#: Wall-clock budget, seconds, of the criteria that search one stiffness at a time (the
#: impact-map certificate): ``certify --time-budget``.
SEARCH_TIME_BUDGET = 240.0
