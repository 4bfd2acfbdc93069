# @package _global_
# Profile "smoke". Each section belongs to one stage; edit only your own.
profile_name: smoke
