# mvvbench import views=[cam0.mp4,cam1.mp4,...] calibration=PATH output=PATH [bvh.path=PATH ...]
# Real footage into the MCAP capture format (datasets/README.md): one video file or image folder
# per camera, in the calibration's camera order, plus optional BVH ground truth.
defaults:
  - train: default     # the profile below sets train sizes (and may pick conf/train/alexnet)
  - _self_
  - profile: quick

output: ???                 # the .mcap file to write
views: ???                  # one source per camera, in calibration order: video files or image folders
calibration: ???            # calibration file
calibration_format: auto    # auto | json | opencv | qualisys (auto: from the name and content)
qualisys_subpixels: 64      # Qualisys sensor sub-pixels per image pixel
frame_rate: null            # Hz; null: the videos' own rate (required for image folders)
start_frame: 0              # first source frame to import
max_frames: null            # null: all (the views must then have the same length)
image_format: jpeg          # how decoded frames are stored: jpeg | png (JPEG/PNG files pass through as they are)
jpeg_quality: 95
progress: true              # tqdm bar over frames

# A view whose frames are not the calibrated size (e.g. 1080-row H.264 video against a 1088-row
# calibration: codec padding). mvvbench/capture/importers/frame_size.py has the details.
size_mismatch: refuse       # refuse | scale (K follows the video: a resized export) | crop | pad (frames cut or
                            # filled to the calibrated size, K unchanged: the same pixels, extra rows or columns)
size_anchor: top_left       # crop/pad: where the calibrated image sits in the frame: top_left (codec padding) | centre
size_pad: replicate         # pad fill: replicate (edge rows/columns) | black (eq. 1 reads it as background)

bvh:
  path: null                # optional ground-truth BVH
  joint_map: null           # a conf/bvh/ name (cmu, biovision, mvvbench) or a YAML path; null: guess
  scale: null               # metres per BVH unit; null: from the map or the performer's height
  time_offset_s: 0.0        # BVH time at the first imported video frame (t_bvh = t_video + offset)
  outside: error            # video frames outside the BVH's time span: error | drop

metadata:
  dataset: imported
  sequence: null            # null: the output file's stem
  performer: ""             # written on every frame's label
  volume_min: [-2.0, -2.0, 0.0]   # capture volume, world metres
  volume_max: [2.0, 2.0, 2.5]
  extra: {}                 # string pairs stored in the metadata record
