# mvvbench estimate CAPTURE model=URI [output=PATH] [bvh=PATH] [images=true] [--follow]:
# a trained Table 2 method's poses for a capture (docs/estimate.md).
capture: ???          # the MCAP capture (the positional argument); with follow=true it may still be being written
model_uri: ???        # model=URI on the command line: models:/NAME/VERSION | runs:/RUN_ID/estimator | an MLflow model folder | an estimator folder
output: null          # MCAP of the estimates: /estimate/skeleton (mvvbench.SkeletonPose), /estimate/skeleton_scene (foxglove.SceneUpdate)
bvh_output: null      # bvh=PATH on the command line: BVH of the estimates (needs rotations: not REG)
images: false         # copy the input views and their calibration into the output MCAP
truth: true           # copy the capture's ground truth (when it has some) into the output MCAP, to see both skeletons in one file
metrics_output: null  # JSON file of the metrics (captures with ground truth)
follow: false         # the live case: estimate frames as they are appended (also --follow)
poll_s: 0.05          # follow: seconds between reads of the growing file
idle_timeout_s: 30    # follow: stop when the file has not grown for this long (the writer finishing it stops at once)
max_frames: null      # follow: stop after this many frames (null: until the capture ends)
progress: true        # a progress bar over the frames
tracking_uri: ${oc.env:MLFLOW_TRACKING_URI,sqlite:///mlflow.db}  # the store models:/ and runs:/ URIs are read from
