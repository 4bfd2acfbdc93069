# @package _global_
# Profile "quick". Each section belongs to one stage; edit only your own.
profile_name: quick
