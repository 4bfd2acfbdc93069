# No augmentation.
name: none
# DA2's parameters, unused by this strategy (every augment config carries them: the code has no defaults).
noise_std: 0.0
blur_sigma_min_deg: 0.0
blur_sigma_max_deg: 0.0
