# DA2 (sec. 3.2.1): DA1, then a Gaussian blur at a random scale and additive Gaussian noise.
name: da2
noise_std: 0.1            # in standardised input units (a shell's training-set std = 1)
blur_sigma_min_deg: 0.0   # blur scale drawn uniformly per sample, degrees of latitude
blur_sigma_max_deg: 5.0   # (one row = 180 / N degrees; the same bins along longitude)
