# What each config value may be, checked when a command's config is composed, before any work
# (mvvbench/base/config_checks.py; docs/configuration.md). One rule per key, by its full dotted path; a
# rule applies wherever its key is in a command's config (profiles put train.*, studio.* ... in all).
#   type: int | number | bool     with min / max (inclusive) and above / below (exclusive)
#   one_of: [a, b, ...]           the choices (a method, a mode); group: NAME: the options of conf/NAME/
#   or: [auto, null]              values accepted besides
#   each: true (length: N)        a list whose items each obey the rule
# A refused value stops the command with one line: `mvvbench run: train.epochs = -1: must be an integer >= 1`.
# Not a Hydra config: nothing composes it.

# --- CNN1 / CNN2 training (conf/train/, sizes in conf/profile/*.yaml; conf/model/) ---
profile_name: {group: profile}
train.arch: {one_of: [small, paper]}
train.conv_widths: {type: int, min: 1, each: true, length: 5, or: [null]}
train.fc_widths: {type: int, min: 1, each: true, length: 2}
train.norm: {one_of: [lrn, batch]}
train.longitude_padding: {one_of: [zeros, circular]}
train.dropout: {type: number, min: 0, max: 1}
train.epochs: {type: int, min: 1}
train.cnn2_epochs: {type: int, min: 1, or: [null]}
train.cnn2_batch_size: {type: int, min: 1, or: [null]}
train.batch_size: {type: int, min: 1}
train.lr: {type: number, above: 0}
train.warmup_epochs: {type: int, min: 0}
train.seed: {type: int, min: 0}
train.optimizer: {one_of: [adamw, sgd]}
train.momentum: {type: number, min: 0, max: 1}
train.weight_decay: {type: number, min: 0}
train.scheduler: {one_of: [cosine, none]}
train.devices: {type: int, min: 1}
train.strategy: {one_of: [auto, ddp]}
train.deterministic: {one_of: [true, false, warn]}
train.num_workers: {type: int, min: 0}
train.checkpoint_every_epochs: {type: int, min: 1}
train.stats_frames: {type: int, min: 1}
train.threads: {type: int, min: 1}
train.enable_progress_bar: {type: bool}
# model.network / regression_model.network: no rules. Their keys are the arguments of whatever class
# _target_ names (AlexNetTrunk's are train.*'s above, and the trunk refuses bad ones when it is built).
# model.name / regression_model.name: labels; Hydra refuses a model= option it cannot find (a plug-in's too).
model.fc: {type: int, min: 1}
model.num_classes: {type: int, min: 2}
model.descriptor_layer: {one_of: [fc1, fc2]}
regression_model.fc: {type: int, min: 1}
regression_model.init_from_cnn1: {type: bool}
augment.name: {group: augment}
augment.noise_std: {type: number, min: 0}
augment.blur_sigma_min_deg: {type: number, min: 0}
augment.blur_sigma_max_deg: {type: number, min: 0}

# --- volume stage (conf/representation/) ---
representation.name: {group: representation}
representation.kind: {one_of: [spatial, dft, cube]}
representation.voxel_size_m: {type: number, above: 0}
representation.matte.source: {one_of: [blue_dominance, background]}
representation.matte.key.black: {type: number, min: 0, below: 1, or: [auto, null]}
representation.matte.key.softness: {type: number, above: 0}
representation.matte.key.margin: {type: number, min: 0}
representation.matte.key.dark: {type: number, min: 0}
representation.matte.background_model: {one_of: [median, mog2]}
representation.matte.background_frames: {type: int, min: 1}
representation.matte.difference_scale: {type: number, above: 0}
representation.decode.reduction: {one_of: [auto, 1, 2, 4, 8]}
representation.decode.min_pixels_per_voxel: {type: number, above: 0}
representation.hull.fusion: {one_of: [product, paper_eq5]}
representation.hull.outside: {one_of: [zero, ignore]}
representation.hull.coarse_to_fine: {type: bool}
representation.hull.cell: {type: int, min: 1}
representation.hull.min_occupancy: {type: number, min: 0, max: 1}
representation.histogram.bins: {type: int, min: 2}
representation.histogram.shells: {type: int, min: 1}
representation.histogram.r_max_m: {type: number, above: 0}
representation.histogram.spacing: {one_of: [linear, log]}
representation.histogram.log_inner_fraction: {type: number, above: 0, below: 1}
representation.histogram.sampling: {one_of: [resample, scatter]}
representation.histogram.radial_samples: {type: int, min: 1}
representation.histogram.steepness: {type: number, above: 0}
representation.dynthresh.enabled: {type: bool}
representation.dynthresh.fixed: {type: number, min: 0, max: 1}
representation.dynthresh.levels: {type: int, min: 2}
representation.dynthresh.grid: {one_of: [linear, log]}
representation.dynthresh.log_min: {type: number, above: 0, below: 1}
representation.dynthresh.smooth_bins: {type: number, min: 0}
representation.dynthresh.min_prominence: {type: number, min: 0, max: 1}
representation.cube.side: {type: int, min: 2}

# --- VOX (conf/vox/; mvvbench.models.vox_training) ---
vox.channels: {type: int, min: 1, each: true}
vox.heatmap_stride: {one_of: [1, 2, 4, 8]}
vox.rotation_head: {type: bool}
vox.rotation_weight: {type: number, min: 0}
vox.heatmap_weight: {type: number, min: 0}
vox.heatmap_sigma: {type: number, above: 0}
vox.epochs: {type: int, min: 1}
vox.batch_size: {type: int, min: 1}
vox.optimizer: {one_of: [adamw, sgd]}
vox.lr: {type: number, above: 0}
vox.momentum: {type: number, min: 0, max: 1}
vox.weight_decay: {type: number, min: 0}
vox.scheduler: {one_of: [cosine, none]}
vox.warmup_epochs: {type: number, min: 0}
vox.yaw_deg: {type: number, min: 0, max: 180}

# --- embeddings (conf/embedding/) and Table 1's SVM (conf/classifier/) ---
embedding.nn.algorithm: {one_of: [brute, kdtree]}
embedding.ple.neighbours: {type: int, min: 1}
embedding.ple.graph_neighbours: {type: int, min: 1}
embedding.ple.projection_candidates: {type: int, min: 1}
embedding.ple.algorithm: {one_of: [brute, kdtree]}
embedding.gp.variant: {one_of: [sparse, exact]}
embedding.gp.pca_dims: {type: int, min: 1, or: [null]}
embedding.gp.inducing_points: {type: int, min: 1}
embedding.gp.iterations: {type: int, min: 1}
embedding.gp.ard: {type: bool}
embedding.gp.hyperparameter_subset: {type: int, min: 1, or: [null]}
embedding.gp.predict_batch: {type: int, min: 1}
embedding.gp.dtype: {one_of: [float32, float64]}
embedding.gp.seed: {type: int, min: 0}
embedding.gplvm.pca_dims: {type: int, min: 1, or: [null]}
embedding.gplvm.latent_dims: {type: int, min: 1}
embedding.gplvm.inducing_points: {type: int, min: 1}
embedding.gplvm.iterations: {type: int, min: 1}
embedding.gplvm.batch_size: {type: int, min: 1}
embedding.gplvm.learning_rate: {type: number, above: 0}
embedding.gplvm.inference_steps: {type: int, min: 1}
embedding.gplvm.inference_learning_rate: {type: number, above: 0}
embedding.gplvm.inference_batch: {type: int, min: 1}
embedding.gplvm.dtype: {one_of: [float32, float64]}
embedding.gplvm.seed: {type: int, min: 0}
classifier.C: {type: number, above: 0}
classifier.gamma: {type: number, above: 0, or: [scale]}
classifier.C_grid: {type: number, above: 0, each: true, or: [null]}
classifier.gamma_scale_grid: {type: number, above: 0, each: true, or: [null]}
classifier.inner_folds: {type: int, min: 2}
classifier.scaling: {one_of: [per_feature, global, floored]}
classifier.variance_floor: {type: number, min: 0}
classifier.seed: {type: int, min: 0}

# --- experiments (conf/run.yaml) ---
main_job.sweep_jobs: {type: int, min: 1}
main_job.robustness: {type: bool}
main_job.learning_curve: {type: bool}
main_job.table2_vox: {type: bool}
learning_curve.strides: {type: int, min: 1, each: true}
robustness.folds: {type: int, min: 1}
robustness.rom.performers: {type: int, min: 1}
robustness.rom.repetitions: {type: int, min: 1}
tracking.log_models: {one_of: [all, paper_split, none]}
experiment.table: {group: experiment, or: [null]}
experiment.rom_test_performers: {type: int, min: 1}
experiment.ballet_test_sequences: {type: int, min: 1}
experiment.fold: {type: int, min: 0, or: [paper]}
experiment.rom_folds: {type: int, min: 1}
experiment.train_seeds: {type: int, min: 1}
experiment.ballet_train_stride: {type: int, min: 1}
experiment.ballet_folds: {type: int, min: 1}
experiment.progress: {type: bool}
experiment.feature_workers: {type: int, min: 1, or: [auto]}
# table1.row/descriptor/classifier and table2.method/kind/probabilistic/rotations: what a row is,
# checked where it is read (mvvbench.base.methods), for plug-in rows as for the paper's.
table2.root: {one_of: [centroid, centroid_plus_train_offset, centroid_plus_pose_offset]}
table2.yaw: {one_of: [histogram_shift, none]}
table2.yaw_reference: {one_of: [histogram, descriptor]}
table2.yaw_neighbours: {type: int, min: 1}
table2.yaw_candidates: {type: int, min: 1}
table2.yaw_latitude_bands: {type: int, min: 1, or: [null]}

# --- synthetic studio (conf/synth.yaml, conf/dataset/, profiles' studio:) ---
seed: {type: int, min: 0}
studio.workers: {type: int, min: 0, or: [auto]}
studio.progress: {type: bool}
studio.image_width: {type: int, min: 1}
studio.image_height: {type: int, min: 1}
studio.jpeg_quality: {type: int, min: 0, max: 100}
studio.rom.performers: {type: int, min: 1}
studio.rom.repetitions: {type: int, min: 1}
studio.ballet.frames_per_sequence: {type: int, min: 1}
studio.ballet.image_width: {type: int, min: 1}
studio.ballet.image_height: {type: int, min: 1}
dataset.name: {group: dataset}
dataset.frame_rate: {type: number, above: 0}
dataset.volume_min: {type: number, each: true, length: 3}
dataset.volume_max: {type: number, each: true, length: 3}
dataset.rig.cameras: {type: int, min: 1}
dataset.rig.jitter_m: {type: number, min: 0}
dataset.rig.focal_px: {type: number, above: 0, or: [auto]}
dataset.rig.fit_margin: {type: number, min: 0, below: 1}
dataset.placement_jitter_m: {type: number, min: 0}
dataset.variation_deg: {type: number, min: 0}
dataset.facing_spread_deg: {type: number, min: 0, max: 180}
dataset.twins: {one_of: [natural, exact]}
dataset.bone_asymmetry: {type: number, min: 0}
dataset.twin_asymmetry_deg: {type: number, min: 0}
dataset.dominance_deg: {type: number, min: 0}
dataset.right_handed: {type: number, min: 0, max: 1}
dataset.motion.source: {one_of: [procedural, bvh]}
dataset.motion.start_s: {type: number, min: 0}

# --- mvvbench features (conf/features.yaml) ---
workers: {type: int, min: 1, or: [auto]}
chunk_frames: {type: int, min: 1}
track: {type: bool}

# --- where synth and features run (conf/synth.yaml, conf/features.yaml; mvvbench.base.executors) ---
executor: {one_of: [local, ray]}
ray.num_cpus: {type: int, min: 1, or: [null]}

# --- mvvbench import (conf/import.yaml) ---
calibration_format: {one_of: [auto, json, opencv, qualisys]}
qualisys_subpixels: {type: number, above: 0}
frame_rate: {type: number, above: 0, or: [null]}
start_frame: {type: int, min: 0}
max_frames: {type: int, min: 1, or: [null]}
image_format: {one_of: [jpeg, png]}
jpeg_quality: {type: int, min: 0, max: 100}
progress: {type: bool}
size_mismatch: {one_of: [refuse, scale, crop, pad]}
size_anchor: {one_of: [top_left, centre]}
size_pad: {one_of: [replicate, black]}
bvh.scale: {type: number, above: 0, or: [null]}
bvh.time_offset_s: {type: number}
bvh.outside: {one_of: [error, drop]}
metadata.volume_min: {type: number, each: true, length: 3}
metadata.volume_max: {type: number, each: true, length: 3}

# --- mvvbench report (conf/report.yaml) ---
# report.runs_profile has no rule: it names the profile the stored runs carry, which may be a lab's own.
report.strict: {type: bool}
report.table1_fc_widths: {type: int, min: 1, each: true, or: [null]}
report.table2_fc_widths: {type: int, min: 1, each: true, or: [null]}
report.figures.dpi: {type: int, min: 1}
report.figures.fig4_columns: {type: int, min: 1}
report.figures.fc: {type: int, min: 1, or: [null]}
report.figures.dynthresh: {type: bool, or: [null]}
report.figures.fig7.frames: {type: int, min: 1}
report.figures.fig7.camera: {type: int, min: 0}
report.figures.fig7.crop_margin: {type: number, min: 0}
report.figures.fig7.panel_height_px: {type: int, min: 1}
report.figures.fig7.bone_thickness_px: {type: int, min: 1}

# --- mvvbench estimate (conf/estimate.yaml) ---
images: {type: bool}
truth: {type: bool}
follow: {type: bool}
poll_s: {type: number, above: 0}
idle_timeout_s: {type: number, above: 0}
