# CNN2 (sec. 3.3.4): CNN1's network with a 63-output head (21 joints x 3, metres, relative to the
# centroid, regressed standardised) and a Euclidean (MSE) loss; the paper trains it with DA2.
# Its epochs are train.cnn2_epochs where the profile sets them, else train.epochs.
name: cnn2
fc: ${model.fc}                    # CNN1's width: REG is compared at each FC column of Table 2
init_from_cnn1: false              # start the trunk from a trained CNN1 of the same shape (the paper: no gain)
network:                           # as conf/model/cnn1.yaml's
  _target_: mvvbench.models.trunk.AlexNetTrunk
  arch: ${train.arch}
  conv_widths: ${train.conv_widths}
  dropout: ${train.dropout}
  norm: ${train.norm}
  longitude_padding: ${train.longitude_padding}
