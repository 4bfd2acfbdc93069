"""Test-only helpers that are not part of the installed package: analytic solids seen by cameras
(:mod:`support.analytic`), a known descriptor -> pose mapping (:mod:`support.synthetic`) and
quaternion helpers the package itself does not use (:mod:`support.quaternion`).

Tests import them as ``from support.analytic import ...`` (``tests/`` is on ``sys.path`` under
pytest, as for ``config_support``); the benchmarks put ``tests/`` on ``sys.path`` themselves.
"""
