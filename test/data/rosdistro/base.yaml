# Cut from ros/rosdistro rosdep/base.yaml at commit 8468e88ccd523427f9131e39d2af0938f1c298b2 (2026-08-22) by
# test/data/rosdistro/extract.py: the rules of the keys package.xml uses, and
# the keys sorting just before and after each of these names (the ones that
# have no entry below are not in the file):
# python3-zstandard, python3-lz4, python3-mcap-pip, python3-mcap, python3-pinocchio,
# python3-mcap-ros2-support-pip, example-robot-data, python3-example-robot-data,
# python3-mujoco, python3-rosbags
euslisp-dev:
  debian: [euslisp-dev]
  ubuntu:
    jammy: [euslisp-dev]
exfat-fuse:
  debian: [exfat-fuse]
  gentoo: [sys-fs/fuse-exfat]
  ubuntu: [exfat-fuse]
python-dev:
  arch: [python]
  debian: [python-dev]
  fedora: [python2-devel]
  nixos: [pythonPackages.python]
  rhel:
    '7': [python2-devel]
    '8': [python2-devel]
  ubuntu:
    '*': [python-dev]
    focal: [python2-dev]
qemu-user-static:
  arch: [qemu-user-static]
  debian: [qemu-user-static]
  fedora: [qemu-user-static]
  ubuntu: [qemu-user-static]
