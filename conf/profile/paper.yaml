# @package _global_
# Profile "paper". Each section belongs to one stage; edit only your own.
profile_name: paper
