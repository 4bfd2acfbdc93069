# NN (sec. 3.3.1): the pose of the nearest training descriptor.
method: nn
description: nearest training descriptor (eq. 10)
nn:
  _target_: mvvbench.embeddings.nearest.NearestNeighbourEmbedding  # the estimator; the keys below are its arguments
  algorithm: brute          # brute | kdtree; brute force wins in 1K-4K dimensions (benchmarks/bench_nearest.py)
