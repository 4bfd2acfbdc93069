# The paper's recipe (sec. 3.2): AlexNet's LRN after conv1 and conv2, zero padding, dropout 0.5.
defaults:
  - default
  - _self_

norm: lrn
longitude_padding: zeros
dropout: 0.5
lr: 3.0e-4
