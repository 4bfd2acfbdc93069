"""mvvbench: marker-less human performance capture from multi-view video.

The package reads as the pipeline, in layers that import only downwards (lowest first;
``tests/test_layers.py`` holds them to it, and packages on one layer do not import each other):

1. ``base``: the packaged config's path, config checks, the content-addressed stage store, the
   MLflow store's names and searches, console errors, worker pools.
2. ``skeleton`` (joints, quaternions, BVH) -> ``capture`` (MCAP captures and cameras) ->
   ``studio`` (synthetic captures) -> ``volume`` (PVH, spherical histograms).
3. ``evaluation`` (the metrics) -> ``embeddings`` (SVM, NN, PLE, GP), ``models`` (CNN1, CNN2):
   the SVM's inner cross-validation scores with the tables' own MAP.
4. ``report`` (tables and figures from the tracked runs) -> ``estimate`` (a logged model on a
   capture) -> ``experiments`` (Hydra sweeps, MLflow runs, the main job).
5. ``cli`` and ``tracking_server``: the commands.

Conventions: docs/conventions.md.
"""

__version__ = "0.1.0"
