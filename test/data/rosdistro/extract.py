# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
Cut the copies in this directory out of a ros/rosdistro checkout (run by hand, not by the tests).

    python test/data/rosdistro/extract.py ROSDISTRO_GIT_DIR [COMMIT]

The copies keep, with the upstream rules unchanged: every rosdep key of package.xml found in
rosdep/base.yaml or rosdep/python.yaml, and, for every name of CHECKED (a key package.xml
declared once, or a near form of one), the keys just before and after where that name would sort
in each file (rosdistro keeps both files sorted), so that the copy itself shows the name is not
there. jazzy/distribution.yaml keeps its header and the repositories that release the ROS
packages package.xml depends on. index.yaml is the REP 153 index of that one distribution (what
ROSDISTRO_INDEX_URL points rosdep at in test_package_xml.py). Each file names the commit.
"""
import os
import subprocess
import sys
import textwrap
import xml.etree.ElementTree as ET
from pathlib import Path

import yaml

HERE = Path(__file__).resolve().parent
PACKAGE_XML = Path(os.environ.get('PC_PACKAGE_XML',
                                  HERE.parents[2] / 'package.xml'))
DEPENDS = ('depend', 'exec_depend', 'build_depend', 'build_export_depend', 'test_depend',
           'buildtool_depend', 'doc_depend')
# Names looked up and not found (package.xml declared the first six until issue 20).
CHECKED = ('python3-zstandard', 'python3-lz4', 'python3-mcap-pip', 'python3-mcap',
           'python3-pinocchio', 'python3-mcap-ros2-support-pip', 'example-robot-data',
           'python3-example-robot-data', 'python3-mujoco', 'python3-rosbags')


def show(git_dir, commit, path):
    """Return the text of path at commit in the rosdistro git directory."""
    return subprocess.run(['git', '--git-dir', git_dir, 'show', f'{commit}:{path}'],
                          capture_output=True, text=True, check=True).stdout


def depend_keys():
    """Return every dependency key of package.xml."""
    root = ET.parse(PACKAGE_XML).getroot()
    return sorted({e.text.strip() for tag in DEPENDS for e in root.iter(tag)})


def neighbours(keys, name):
    """Return the keys just before and after where name sorts among the sorted keys."""
    before = [k for k in keys if k < name]
    after = [k for k in keys if k > name]
    return ([before[-1]] if before else []) + ([after[0]] if after else [])


def rosdep_copy(text, wanted, header):
    """Return header + the top-level entries of a rosdep YAML text whose key is in wanted."""
    blocks, current = {}, None
    for line in text.splitlines():
        if line and not line.startswith((' ', '#')) and line.endswith(':'):
            current = line[:-1]
            blocks[current] = [line]
        elif current is not None and line.strip() and not line.startswith('#'):
            blocks[current].append(line)
    keys = sorted(blocks)
    keep = {k for k in keys if k in wanted}
    for name in CHECKED:
        if name not in blocks:
            keep.update(neighbours(keys, name))
    return header + '\n'.join(line for k in sorted(keep) for line in blocks[k]) + '\n'


def main(argv):
    """Write base.yaml, python.yaml, jazzy/distribution.yaml and index.yaml here."""
    git_dir = argv[0]
    commit = argv[1] if len(argv) > 1 else subprocess.run(
        ['git', '--git-dir', git_dir, 'rev-parse', 'HEAD'], capture_output=True, text=True,
        check=True).stdout.strip()
    date = subprocess.run(['git', '--git-dir', git_dir, 'show', '-s', '--format=%cs', commit],
                          capture_output=True, text=True, check=True).stdout.strip()
    wanted = set(depend_keys())
    for name in ('base.yaml', 'python.yaml'):
        names = textwrap.wrap(', '.join(CHECKED), 90, initial_indent='# ',
                              subsequent_indent='# ')
        header = (f'# Cut from ros/rosdistro rosdep/{name} at commit {commit} ({date}) by\n'
                  '# test/data/rosdistro/extract.py: the rules of the keys package.xml uses, and\n'
                  '# the keys sorting just before and after each of these names (the ones that\n'
                  '# have no entry below are not in the file):\n' + '\n'.join(names) + '\n')
        (HERE / name).write_text(rosdep_copy(show(git_dir, commit, f'rosdep/{name}'), wanted,
                                             header))
    distribution = yaml.safe_load(show(git_dir, commit, 'jazzy/distribution.yaml'))
    repositories = {}
    for repo, entry in distribution['repositories'].items():
        release = entry.get('release')
        if release is None:
            continue
        if wanted & set(release.get('packages') or [repo]):
            repositories[repo] = entry
    distribution['repositories'] = repositories
    (HERE / 'jazzy').mkdir(exist_ok=True)
    (HERE / 'jazzy' / 'distribution.yaml').write_text(
        f'# Cut from ros/rosdistro jazzy/distribution.yaml at commit {commit} ({date}) by\n'
        '# test/data/rosdistro/extract.py: the header and the repositories releasing a ROS\n'
        '# package that package.xml depends on, entries unchanged.\n'
        + yaml.safe_dump(distribution, sort_keys=True))
    index = yaml.safe_load(show(git_dir, commit, 'index-v4.yaml'))
    jazzy = dict(index['distributions']['jazzy'])
    jazzy.pop('distribution_cache', None)   # rosdep reads the distribution file, offline
    (HERE / 'index.yaml').write_text(
        f'# ros/rosdistro index-v4.yaml at commit {commit} ({date}), the jazzy entry only,\n'
        '# without its distribution_cache URL (REP 153).\n'
        + yaml.safe_dump({'distributions': {'jazzy': jazzy}, 'type': 'index',
                          'version': index['version']}, sort_keys=True))


if __name__ == '__main__':
    main(sys.argv[1:])
