# mvvbench synth dataset=rom|ballet profile=smoke|quick|paper output=PATH
# A synthetic multi-view capture of the chosen dataset, written in the MCAP capture format.
# Sizes (performers, frames, resolution) come from the profile's `studio:` section.
defaults:
  - train: default     # the profile below sets train sizes (and may pick conf/train/alexnet)
  - dataset: rom
  - _self_
  - profile: quick

output: ???          # ROM: a .mcap file (or a directory, holding rom.mcap); Ballet: a directory
seed: 1             # the reported captures; seed 0 is the development seed settings are chosen on (docs/protocol.md)
executor: local      # where studio.workers render: local (processes on this machine) | ray (docs/scale_out.md)
ray:
  address: null      # null: a cluster of num_cpus on loopback for this call; host:port or auto: an existing one
  num_cpus: null     # that local cluster's CPUs (null: all of this machine's)

studio:              # sizes: overridden by the profile
  workers: auto      # render processes; 0 = in this process; auto = one per CPU core
  progress: true     # tqdm bar over frames
  image_width: 320
  image_height: 240
  jpeg_quality: 90
  rom:
    performers: 10
    repetitions: 3
  ballet:
    frames_per_sequence: 80

performers:          # who stands in the studio; a dataset may override parts (dataset.performers)
  height_m: [1.50, 1.95]
  limb_scale: [0.94, 1.06]
  girth: [0.85, 1.3]
  bottom: {shorts: 0.3, trousers: 0.45, dress: 0.25}
  sleeves: {short: 0.5, long: 0.5}
  skin_bgr: [[60, 85, 120], [90, 125, 170], [120, 160, 205], [150, 185, 225], [45, 60, 85]]
  # garments, BGR 0-255. As on a real chroma-key stage, none is the key colour: navy
  # [90, 30, 20], denim [150, 100, 55] or light blue [170, 120, 80] score like the screen on
  # eq. 1 and vanish from the matte (add them back to study that failure). Black and grey
  # ones are kept: they are dark, not blue, and test the key's unlit-pixel gate.
  garment_bgr: [[40, 40, 190], [60, 160, 60], [200, 200, 200], [30, 160, 220], [120, 60, 130],
                [35, 30, 30], [70, 70, 70], [40, 90, 150]]
  shoe_bgr: [[35, 35, 35], [200, 200, 200], [40, 60, 110]]

backdrop:            # the blue screen and its imperfections (see mvvbench.studio.backdrop)
  screen_bgr: [200, 75, 20]     # a chroma-key blue (eq. 1 scores it ~0.3)
  floor_bgr: [180, 85, 35]
  ceiling_bgr: [22, 22, 25]     # the unlit grid above the screen
  wall_margin_m: 1.5   # screen radius beyond the camera ring
  wall_height_m: 4.5
  lamps: 5
  lamp_strength: 0.35
  falloff: 0.3
  vignetting: 0.35
  shadow_strength: 0.5
  shadow_sigma_m: 0.18
  spill: 0.25          # blue spill on the performer (rim and floor bounce), fraction of the screen colour
  noise_sigma: 2.5     # sensor noise, grey levels
  ambient: 0.4
  key_light: [0.3, -0.5, 1.0]
