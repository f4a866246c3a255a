# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
The copyright and license header of every source file (ROS REP 2004): check it, or write it.

`python scripts/license_headers.py` lists the files without the header (exit 1 if any);
`--write` puts it at the top of each (after a shebang line). test/test_license_headers.py runs
the check. Written by hand: ament_copyright, the ROS tool for this, is not on PyPI.
"""
import argparse
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
HEADER = ('# Copyright 2026 primary_controller maintainers\n'
          '# SPDX-License-Identifier: Apache-2.0\n')
FOLDERS = ('primary_controller', 'test', 'scripts', 'launch')
TOP_FILES = ('setup.py',)


def source_files(repo=REPO):
    """Return the Python sources of the repository that carry the header, sorted."""
    files = [repo / name for name in TOP_FILES]
    for folder in FOLDERS:
        files += (repo / folder).rglob('*.py')
    return sorted(p for p in files if p.is_file())


def has_header(text):
    """Return whether text starts with the header (after an optional shebang line)."""
    if text.startswith('#!'):
        text = text.split('\n', 1)[1] if '\n' in text else ''
    return text.startswith(HEADER)


def with_header(text):
    """Return text with the header put after its shebang line (if any)."""
    if has_header(text):
        return text
    if text.startswith('#!'):
        shebang, _, rest = text.partition('\n')
        return f'{shebang}\n{HEADER}{rest}'
    return HEADER + text


def missing(repo=REPO):
    """Return the source files without the header, relative to repo."""
    return [p.relative_to(repo) for p in source_files(repo)
            if not has_header(p.read_text(encoding='utf-8'))]


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0].strip())
    parser.add_argument('--write', action='store_true', help='add the header where it lacks')
    args = parser.parse_args(argv)
    lacking = missing()
    if args.write:
        for path in lacking:
            full = REPO / path
            full.write_text(with_header(full.read_text(encoding='utf-8')), encoding='utf-8')
        print(f'header written to {len(lacking)} files')
        return 0
    for path in lacking:
        print(f'{path}: no copyright and SPDX license header')
    return 1 if lacking else 0


if __name__ == '__main__':
    sys.exit(main())
