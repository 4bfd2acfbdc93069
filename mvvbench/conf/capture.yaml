# Limits of the capture reader (mvvbench.capture), read whenever any command opens a capture
# (info, features, run, estimate, report). Not a Hydra config: edit this file, or the copy in
# $MVVBENCH_CONF. docs/capture_format.md ("Reading untrusted files") says what each limit guards.
max_uncompressed_mib: 256   # largest chunk (after decompression) or record a reader will inflate or load, MiB
