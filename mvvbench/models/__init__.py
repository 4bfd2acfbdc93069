"""CNN1 and CNN2 (secs. 3.2, 3.3.4): AlexNet-shaped networks over spherical histograms.

Modules: ``trunk`` (the conv + FC trunk, two sizes), ``augment`` (DA1, DA2), ``data``
(frames, splits, loaders), ``cnn1`` / ``cnn2`` (Lightning modules), ``train`` (``fit_cnn1``,
``fit_cnn2``), ``descriptors`` (``extract``), ``inference`` (``predict_positions``,
``predict_class_scores``).
"""
