# The setting that helped on the shared f1tenth bags (issue 5 note): the model's max range
# at the LiDAR's 30 m instead of 10 m, so that walls far ahead and behind constrain the
# along-track position. Everything else is the library default.
ray_casting:
  max_range_m: 30.0
