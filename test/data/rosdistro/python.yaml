# Cut from ros/rosdistro rosdep/python.yaml at commit 8468e88ccd523427f9131e39d2af0938f1c298b2 (2026-08-22) by
# test/data/rosdistro/extract.py: the rules of the keys package.xml uses, and
# the keys sorting just before and after each of these names (the ones that
# have no entry below are not in the file):
# python3-zstandard, python3-lz4, python3-mcap-pip, python3-mcap, python3-pinocchio,
# python3-mcap-ros2-support-pip, example-robot-data, python3-example-robot-data,
# python3-mujoco, python3-rosbags
epydoc:
  arch: [epydoc]
  debian: [python-epydoc]
  freebsd: [epydoc]
  gentoo: [dev-python/epydoc]
  macports: [py27-epydoc]
  osx:
    pip:
      packages: [epydoc]
  ubuntu: [python-epydoc]
exhale-pip:
  debian:
    pip:
      packages: [exhale]
  fedora:
    pip:
      packages: [exhale]
  ubuntu:
    pip:
      packages: [exhale]
mcap-ros2-support:
  debian:
    pip:
      packages: [mcap-ros2-support]
  fedora:
    pip:
      packages: [mcap-ros2-support]
  gentoo:
    pip:
      packages: [mcap-ros2-support]
  nixos:
    pip:
      packages: [mcap-ros2-support]
  osx:
    pip:
      packages: [mcap-ros2-support]
  ubuntu:
    pip:
      packages: [mcap-ros2-support]
python3-colcon-common-extensions:
  debian: [python3-colcon-common-extensions]
  fedora: [python3-colcon-common-extensions]
  rhel: ['python%{python3_pkgversion}-colcon-common-extensions']
  ubuntu: [python3-colcon-common-extensions]
python3-events-pip:
  debian:
    pip:
      packages: [Events]
  fedora:
    pip:
      packages: [Events]
  ubuntu:
    pip:
      packages: [Events]
python3-expiringdict:
  debian: [python3-expiringdict]
  nixos: [python3Packages.expiringdict]
  ubuntu: [python3-expiringdict]
python3-flake8-quotes:
  debian:
    '*': [python3-flake8-quotes]
    bullseye:
      pip:
        packages: [flake8-quotes]
  fedora: [python3-flake8-quotes]
  freebsd: [devel/py-flake8-quotes]
  nixos: []
  openembedded: [python3-flake8-quotes@meta-ros-common]
  opensuse: [python3-flake8-quotes]
  rhel:
    '*': [python3-flake8-quotes]
    '7': null
    '8': null
  ubuntu:
    '*': [python3-flake8-quotes]
    bionic: null
    focal: null
python3-lxml:
  alpine: [py3-lxml]
  arch: [python-lxml]
  debian: [python3-lxml]
  fedora: [python3-lxml]
  freebsd: [devel/py-lxml]
  gentoo: [dev-python/lxml]
  nixos: [python3Packages.lxml]
  openembedded: [python3-lxml@openembedded-core]
  opensuse: [python3-lxml]
  osx:
    pip:
      packages: [lxml]
  rhel: ['python%{python3_pkgversion}-lxml']
  ubuntu: [python3-lxml]
python3-magic:
  arch: [python-magic]
  debian: [python3-magic]
  fedora: [python3-magic]
  gentoo: [dev-python/python-magic]
  nixos: [python3Packages.magic]
  opensuse: [python-magic]
  ubuntu: [python3-magic]
python3-matplotlib:
  alpine: [py3-matplotlib]
  arch: [python-matplotlib]
  debian: [python3-matplotlib]
  fedora: [python3-matplotlib]
  freebsd: [math/py-matplotlib]
  gentoo: [dev-python/matplotlib]
  nixos: [python3Packages.matplotlib]
  openembedded: [python3-matplotlib@meta-python]
  opensuse: [python3-matplotlib]
  osx:
    pip:
      depends: [pkg-config, freetype, libpng12-dev]
      packages: [matplotlib]
  rhel:
    '*': ['python%{python3_pkgversion}-matplotlib']
    '7': null
  slackware: [python3-matplotlib]
  ubuntu: [python3-matplotlib]
python3-mavproxy-pip:
  debian:
    pip:
      packages: [MAVProxy]
  fedora:
    pip:
      packages: [MAVProxy]
  ubuntu:
    pip:
      packages: [MAVProxy]
python3-mccabe:
  arch: [python-mccabe]
  debian: [python3-mccabe]
  fedora: [python3-mccabe]
  gentoo: [dev-python/mccabe]
  nixos: [python3Packages.mccabe]
  opensuse: [python3-mccabe]
  rhel: [python3-mccabe]
  ubuntu: [python3-mccabe]
python3-mss-pip:
  '*':
    pip:
      packages: [mss]
python3-mujoco-mjx-pip:
  '*':
    pip:
      packages: [mujoco-mjx]
python3-mujoco-pip:
  debian:
    pip:
      packages: [mujoco]
  ubuntu:
    pip:
      packages: [mujoco]
python3-numpy:
  alpine: [py3-numpy]
  arch: [python-numpy]
  debian: [python3-numpy]
  fedora: [python3-numpy]
  freebsd: [math/py-numpy]
  gentoo: [dev-python/numpy]
  nixos: [python3Packages.numpy]
  openembedded: [python3-numpy@openembedded-core]
  opensuse: [python3-numpy]
  rhel: ['python%{python3_pkgversion}-numpy']
  ubuntu: [python3-numpy]
python3-pil-imagetk:
  alpine: [py3-pillow]
  arch: [python-pillow]
  debian: [python3-pil.imagetk]
  fedora: [python3-pillow-tk]
  freebsd: [graphics/py-pillow]
  gentoo: [dev-python/pillow]
  nixos: [python3Packages.pillow]
  openembedded: [python3-pillow@meta-python]
  opensuse: [python3-Pillow]
  osx:
    pip:
      packages: [Pillow]
  rhel: [python3-pillow-tk]
  slackware:
    slackpkg:
      packages: [python3-pillow]
  ubuntu: [python3-pil.imagetk]
python3-pip:
  alpine: [py3-pip]
  debian: [python3-pip]
  fedora: [python3-pip]
  gentoo: [dev-python/pip]
  nixos: [python3Packages.pip]
  openembedded: [python3-pip@openembedded-core]
  opensuse: [python3-pip]
  rhel: [python3-pip]
  ubuntu: [python3-pip]
python3-pytest:
  alpine: [py3-pytest]
  arch: [python-pytest]
  debian: [python3-pytest]
  fedora: [python3-pytest]
  freebsd: [devel/py-pytest]
  gentoo: [dev-python/pytest]
  nixos: [python3Packages.pytest]
  openembedded: [python3-pytest@openembedded-core]
  opensuse: [python3-pytest]
  osx:
    pip:
      packages: [pytest]
  rhel: ['python%{python3_pkgversion}-pytest']
  ubuntu: [python3-pytest]
python3-pytest-timeout:
  arch: [python-pytest-timeout]
  debian: [python3-pytest-timeout]
  fedora: [python3-pytest-timeout]
  freebsd: [devel/py-pytest-timeout]
  gentoo: [dev-python/pytest-timeout]
  nixos: [python3Packages.pytest-timeout]
  openembedded: [python3-pytest-timeout@meta-python]
  opensuse: [python3-pytest-timeout]
  rhel: ['python%{python3_pkgversion}-pytest-timeout']
  ubuntu: [python3-pytest-timeout]
python3-pytest-xdist:
  arch: [python-pytest-xdist]
  debian: [python3-pytest-xdist]
  fedora: [python3-pytest-xdist]
  gentoo: [dev-python/pytest-xdist]
  nixos: [python3Packages.pytest-xdist]
  opensuse: [python3-pytest-xdist]
  rhel:
    "*": [python3-pytest-xdist]
    "7": ['python%{python3_pkgversion}-pytest-xdist']
  ubuntu: [python3-pytest-xdist]
python3-rocker:
  debian: [python3-rocker]
  ubuntu: [python3-rocker]
python3-rosbags-pip:
  debian:
    pip:
      packages: [rosbags]
  osx:
    pip:
      packages: [rosbags]
  ubuntu:
    pip:
      packages: [rosbags]
python3-rosdep:
  alpine: [rosdep]
  debian: [python3-rosdep]
  fedora: [python3-rosdep]
  gentoo: [dev-util/rosdep]
  rhel: ['python%{python3_pkgversion}-rosdep']
  ubuntu: [python3-rosdep]
python3-yaml:
  alpine: [py3-yaml]
  arch: [python-yaml]
  debian: [python3-yaml]
  fedora: [python3-PyYAML]
  freebsd: [devel/py-pyyaml]
  gentoo: [dev-python/pyyaml]
  nixos: [python3Packages.pyyaml]
  openembedded: [python3-pyyaml@openembedded-core]
  opensuse: [python3-PyYAML]
  osx:
    pip:
      packages: [pyyaml]
  rhel: ['python%{python3_pkgversion}-yaml']
  ubuntu: [python3-yaml]
python3-zmq:
  arch: [python-pyzmq]
  debian: [python3-zmq]
  fedora: [python3-zmq]
  gentoo: [dev-python/pyzmq]
  nixos: [python3Packages.pyzmq]
  rhel: [python3-zmq]
  ubuntu: [python3-zmq]
python3-zxing-cpp:
  alpine: [py3-zxing-cpp]
  debian: [python3-zxing-cpp]
  fedora: [python3-zxing-cpp]
  rhel:
    '*': [python3-zxing-cpp]
    '8': null
    '9': null
  ubuntu:
    '*': [python3-zxing-cpp]
    focal: null
    jammy: null
