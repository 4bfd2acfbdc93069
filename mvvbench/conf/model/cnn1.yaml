# CNN1 (sec. 3.2): AlexNet-shaped 20-way pose classifier; an FC layer's activations are the descriptor.
name: cnn1
fc: ${train.fc_widths[1]}          # width of the descriptor layers fc1/fc2 (the paper compares 1K and 4K; default the larger)
num_classes: 20
descriptor_layer: fc2              # fc1 | fc2: what descriptors.extract returns
# The descriptor network (mvvbench.models.network's contract): the class, and its own arguments
# (it also gets in_channels, representation and fc_width = model.fc from the benchmark).
network:
  _target_: mvvbench.models.trunk.AlexNetTrunk
  arch: ${train.arch}                # small (64 x 64 x 5 input, CPU) | paper (227 x 227 x 5, sec. 3.2)
  conv_widths: ${train.conv_widths}  # conv1..conv5 channels; null: the arch's own
  dropout: ${train.dropout}          # before FC1 and FC2, training only
  norm: ${train.norm}                # lrn (the paper's, after conv1 and conv2) | batch (after every conv)
  longitude_padding: ${train.longitude_padding}  # zeros | circular (longitude wraps; DFT inputs: zeros)
