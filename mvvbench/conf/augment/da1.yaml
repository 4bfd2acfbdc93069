# DA1 (sec. 3.2.1): random circular roll of the longitude axis per sample (a rotation about +Z).
# Skipped for DFT histograms, which are invariant to it.
name: da1
