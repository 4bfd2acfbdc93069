# CNN1 (sec. 3.2): AlexNet-shaped 20-way pose classifier; an FC layer's activations are the descriptor.
name: cnn1
arch: ${train.arch}                # small (64 x 64 x 5 input, CPU) | paper (227 x 227 x 5, sec. 3.2)
conv_widths: ${train.conv_widths}  # conv1..conv5 channels; null: the arch's own
fc: ${train.fc_widths[1]}          # FC1/FC2 width (the paper compares 1K and 4K; default the larger)
dropout: ${train.dropout}          # before FC1 and FC2, training only
norm: ${train.norm}                # lrn (the paper's, after conv1 and conv2) | batch (after every conv)
longitude_padding: ${train.longitude_padding}  # zeros | circular (longitude wraps; DFT inputs: zeros)
num_classes: 20
descriptor_layer: fc2              # fc1 | fc2 (after ReLU): what descriptors.extract returns
