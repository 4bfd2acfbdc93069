# CNN1/CNN2 training (mvvbench.models.train): the one home of every training setting. A profile
# sets only the sizes marked ??? below; conf/train/alexnet.yaml is the paper's recipe (the paper
# profile picks it). benchmarks/bench_training.py measures the rate and the fit.
arch: ???                 # small (64 x 64 x 5 input, CPU) | paper (227 x 227 x 5, sec. 3.2)
conv_widths: ???          # conv1..conv5 channels; null: the arch's own
fc_widths: ???            # [FC1/FC2 widths the studies compare]: the paper's 1K and 4K, scaled with the convs
epochs: ???               # CNN1
cnn2_epochs: ???          # CNN2; null: train.epochs
batch_size: ???
cnn2_batch_size: ???      # CNN2; null: train.batch_size
# The recipe. On ~800 ROM frames the paper's LRN + dropout 0.5 reached 61% training accuracy in 30
# epochs (underfit); batch norm, no dropout and wrapping longitude reach 96-97% in 40.
norm: batch               # lrn (the paper's, after conv1 and conv2) | batch (after every conv)
longitude_padding: circular  # zeros | circular (longitude wraps; DFT inputs get zeros whatever this says)
dropout: 0.0              # before FC1 and FC2, training only
lr: 1.0e-3
warmup_epochs: 0          # linear ramp of lr over this many epochs before the schedule
seed: 0
optimizer: adamw          # adamw | sgd (momentum)
momentum: 0.9             # sgd only
weight_decay: 1.0e-4
scheduler: cosine         # cosine | none
stats_frames: 2048        # frames sampled for the per-shell input standardisation
# Where and how it runs.
accelerator: auto         # cpu here; cuda on a GPU machine, unchanged code
devices: 1                # > 1: data-parallel over that many processes (needs strategy: ddp)
strategy: auto            # auto (one process) | ddp (DDP ranks spawned per fit; gloo on CPU, NCCL on GPU)
precision: 32-true
deterministic: warn       # deterministic algorithms; warn (not fail) for ops CUDA lacks them for
threads: 1                # torch + BLAS threads of a cell's numerical work (each DDP rank's too). CPU kernels split
                          # their sums by thread, so the count changes the figures (3.3 MAP points on one CNN1 cell
                          # at 389a5b5): fixed, and in every training stage's key. The main job runs cells side by side
                          # (main_job.sweep_jobs) rather than threads within one.
# Presentation only (mvvbench.models.settings.PRESENTATION_KEYS): no stage key holds them.
num_workers: 0            # loader processes (the joblib launcher has crashed with more)
checkpoint_every_epochs: 5  # last.ckpt every k epochs and after the last (a killed fit resumes from there). Each save
                          # writes weights and optimiser state (23 MB for CNN2 at quick, FC 1K): one fit of it took 22.4 s
                          # with a save every epoch, 20.6 s every 5 (same weights; bench_training.py fit, 2 runs each)
enable_progress_bar: true
