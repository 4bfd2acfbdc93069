"""The base layer: what every other layer may use, importing nothing of mvvbench above it.

The packaged config's path (``paths``), config checks (``config_checks``), the console's one-line
errors (``console``), worker pools (``executors``), process identity (``owner``), the
content-addressed stage store (``content_store``, ``stages``) and the MLflow store's names and
searches (``tracking_store``).
"""
