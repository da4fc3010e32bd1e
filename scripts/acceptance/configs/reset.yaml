# Sensor resetting on (issue 6's kidnap and global experiments):
#   sextant experiment kidnap --map MAP.yaml --runs 20 --config scripts/acceptance/configs/reset.yaml
global:
  reset:
    enabled: true
