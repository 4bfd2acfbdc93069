# The DFT-magnitude variant (sec. 3.1.2): |DFT| of each latitude row along longitude,
# (shells, N, N // 2 + 1), invariant to rotation about the vertical axis.
defaults:
  - spatial
  - _self_

name: dft
kind: dft
