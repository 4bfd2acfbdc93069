# DA2 (sec. 3.2.1): DA1, then a Gaussian blur at a random scale and additive Gaussian noise.
# The paper gives no magnitudes. At N = 64 a blur of up to 5 degrees (1.8 bins) kept CNN1-small
# at 95-96% training accuracy after 40 epochs, 2.5 degrees at 96-97.5%, with the same held-out
# figures (benchmarks/bench_training.py fit); the noise (0.1 vs 0.05) made no measurable difference.
name: da2
noise_std: 0.1            # in standardised input units (a shell's training-set std = 1)
blur_sigma_min_deg: 0.0   # blur scale drawn uniformly per sample, degrees of latitude
blur_sigma_max_deg: 2.5   # (one row = 180 / N degrees; the same bins along longitude)
