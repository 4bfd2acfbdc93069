# Profile study's sizes of conf/embedding/gplvm.yaml: the quick profile's (profile/study.yaml builds on profile/quick.yaml).
defaults:
  - quick_gplvm
