# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""Every source file carries the copyright and SPDX header, and the LICENSE is Apache-2.0."""
import hashlib
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / 'scripts'))

import license_headers  # noqa: E402

# The Apache License 2.0 text as apache.org publishes it (the file colcon, rclpy and most ROS 2
# packages ship as LICENSE).
APACHE_2_0_MD5 = '3b83ef96387f14655fc854ddc3c6bd57'


def test_every_source_file_has_the_header():
    assert license_headers.source_files(), 'no source file found'
    assert license_headers.missing() == []


def test_the_check_finds_a_file_without_it_and_the_writer_keeps_a_shebang(tmp_path):
    (tmp_path / 'primary_controller').mkdir()
    (tmp_path / 'setup.py').write_text(license_headers.HEADER + 'print(1)\n')
    tool = tmp_path / 'primary_controller' / 'tool.py'
    tool.write_text('#!/usr/bin/env python3\n"""A tool."""\n')
    assert license_headers.missing(tmp_path) == [Path('primary_controller/tool.py')]
    text = license_headers.with_header(tool.read_text())
    assert text.startswith('#!/usr/bin/env python3\n# Copyright 2026 primary_controller')
    assert license_headers.has_header(text) and license_headers.with_header(text) == text


def test_the_license_is_apache_2_0_as_package_xml_and_setup_py_say():
    text = (REPO / 'LICENSE').read_bytes()
    assert hashlib.md5(text).hexdigest() == APACHE_2_0_MD5
    assert '<license>Apache-2.0</license>' in (REPO / 'package.xml').read_text()
    assert "license='Apache-2.0'" in (REPO / 'setup.py').read_text()
