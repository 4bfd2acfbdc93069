# DA1 (sec. 3.2.1): random circular roll of the longitude axis per sample (a rotation about +Z).
# Skipped for DFT histograms, which are invariant to it.
name: da1
# DA2's parameters, unused by this strategy (every augment config carries them: the code has no defaults).
noise_std: 0.0
blur_sigma_min_deg: 0.0
blur_sigma_max_deg: 0.0
