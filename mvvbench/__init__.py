"""mvvbench: marker-less human performance capture from multi-view video.

The package reads as the pipeline: ``capture`` (MCAP captures and cameras) ->
``studio`` (synthetic captures) -> ``volume`` (PVH, spherical histograms) ->
``models`` / ``embeddings`` (CNN1, CNN2, SVM, NN, PLE, GP) -> ``evaluation`` ->
``experiments`` (Hydra + MLflow) -> ``report``. Conventions: docs/conventions.md.
"""

__version__ = "0.1.0"
