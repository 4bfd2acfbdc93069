# PLE (sec. 3.3.2): K geodesic neighbours on a kNN graph over the training descriptors.
method: ple
description: geodesic-weighted K neighbours on a kNN graph (eq. 11)
ple:
  _target_: mvvbench.embeddings.piecewise_linear.PiecewiseLinearEmbedding  # the estimator; the keys below are its arguments
  neighbours: 5             # K of eq. 11 (the paper's choice)
  graph_neighbours: 5       # degree of the kNN graph (before symmetrisation)
  projection_candidates: 3  # nearest nodes whose edges the query is projected onto
  algorithm: brute          # brute | kdtree
