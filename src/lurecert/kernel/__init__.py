"""The trusted kernel: schema readers and exact / validated checks of every certificate kind.

Imports only the standard library, numpy and python-flint (no solver, no plotting);
``lurecert verify`` runs on it alone. Solver code imports these modules, never the
reverse (``tests/test_layering.py``).
"""
