# The spatial spherical histogram S (sec. 3.1.1): (shells, N, N) per frame.
# Every key is read by mvvbench.volume.config.RepresentationConfig; profiles size `histogram.bins`.
name: spatial
kind: spatial                # spatial | dft (|DFT| along longitude, (shells, N, N // 2 + 1))
voxel_size_m: 0.05           # the paper's 5 cm voxels
matte:
  source: blue_dominance     # blue_dominance (eq. 1) | background (footage without a blue screen)
  key:                       # keyer clip levels on eq. 1 (null: the literal eq. 1, see mattes.py)
    black: auto              # the screen's level per view: auto (the mode of eq. 1 + margin) or a value in [0, 1)
    softness: 0.12           # matte rises from 0 at `black` to 1 at `black + softness`
    margin: 0.05             # auto: above the screen's level, for sensor noise and the lamps' falloff
    dark: 30.0               # R + G + B below this (8-bit units) is unlit: matte 0 (dark skin in shade sums ~70)
  background_model: median   # median | mog2: the per-camera background for `source: background`
  background_frames: 25      # frames sampled evenly over the capture to fit the background
  difference_scale: 25.0     # BGR distance (8-bit units) at which the difference matte reaches 0.63
decode:
  reduction: auto            # auto | 1 | 2 | 4 | 8: JPEG reduced decode (auto: the largest that keeps
  min_pixels_per_voxel: 1.0  #   a far voxel at least this many reduced pixels wide in every camera)
hull:
  fusion: product            # product (prod_c p(V|c), default) | paper_eq5 (the printed formula)
  outside: zero              # zero: a voxel outside a view is empty | ignore: leave that view out
  coarse_to_fine: true       # carve cells whose occupancy bound is below min_occupancy (product only)
  cell: 4                    # coarse cell edge, voxels
  min_occupancy: 1.0e-4      # carving bound = per-voxel tolerance vs the dense hull; keep <= dynthresh.log_min
histogram:
  bins: 32                   # N (latitude rows = longitude columns); the paper uses 227
  shells: 5                  # radial shells = CNN input channels
  r_max_m: 1.2               # outer radius about the centroid, metres
  spacing: linear            # linear: {0, .2, ..., 1} R_max | log: 0, then doubling radii up to R_max
  log_inner_fraction: 0.0625 # log spacing: first nonzero edge / R_max
  sampling: resample         # resample: bins sampled into V (dense, smooth) | scatter: each voxel to its bin
  radial_samples: 4          # resample: samples per bin along the radius, equal-volume
  steepness: 20.0            # k in sigmoid(k (p - D)); k = 1 is the paper's literal (nearly flat) choice
dynthresh:
  enabled: true              # D from the valley of the occupancy histogram (eqs. 8-9); false: D = fixed
  fixed: 0.5                 # D when disabled, or when a frame has no occupancy
  levels: 128                # tau grid points in [0, 1]
  grid: log                  # log (geometric from log_min: product fusion spreads p over decades) | linear
  log_min: 1.0e-4
  smooth_bins: 2.0           # Gaussian smoothing of the occupancy histogram, grid steps
  min_prominence: 0.1        # a histogram peak is a mode if its prominence >= this x the largest
