# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
The parameter documentation is what the PARAMETERS specs write (`control.parameter_docs`).

config/*.yaml (comments, defaults kept) and the tables of README.md, docs/recorder.md and
docs/sim.md, between their markers, are compared with what the generator writes; one word
changed in any of them, or in a spec, is a difference naming the file.
"""
import dataclasses
import shutil

import pytest
import yaml

from conftest import REPO
from primary_controller.control import controller_config, parameter_docs, plant_config
from primary_controller.control.parameter_docs import (differences, DocsError, generated, main,
                                                       NODES, render_table)
from primary_controller.control.parameters import node_parameters

FILES = ['config/paper_2dof.yaml', 'config/recorder.yaml', 'config/plant.yaml', 'README.md',
         'docs/recorder.md', 'docs/sim.md']


@pytest.fixture
def tree(tmp_path):
    """Return a copy of the documented files (config/, README.md, docs/)."""
    for name in FILES:
        (tmp_path / name).parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(REPO / name, tmp_path / name)
    return tmp_path


def test_the_committed_files_are_what_the_specs_write():
    diffs = differences(REPO)
    assert not diffs, ('run `make docs` (python -m primary_controller.control.parameter_docs):\n'
                       + '\n'.join(diffs.values())[:4000])
    assert sorted(str(p.relative_to(REPO)) for p in generated(REPO)) == sorted(FILES)


@pytest.mark.parametrize('name, old, new', [
    ('config/plant.yaml', 'restarts the plant at the new', 'restarts the plant at the next'),
    ('README.md', 'longest accepted trajectory, s', 'longest accepted trajectory, ms'),
    ('docs/recorder.md', 'MCAP chunk compression', 'MCAP file compression'),
])
def test_one_word_changed_in_a_documented_file_is_a_difference(tree, name, old, new, capsys):
    path = tree / name
    text = path.read_text()
    assert text.count(sentence_case(old, text)) == 1
    path.write_text(text.replace(sentence_case(old, text), sentence_case(new, text)))
    assert list(differences(tree)) == [path]
    assert main(['--check', '--root', str(tree)]) == 1
    assert f'{path}: differs from the PARAMETERS specs (run make docs)' in capsys.readouterr().err
    assert main(['--root', str(tree)]) == 0                    # written again
    assert path.read_text() == text and not differences(tree)


def sentence_case(words, text):
    """Return words as text holds them (a sentence's first word capitalized)."""
    return words if words in text else words[:1].upper() + words[1:]


def test_one_word_changed_in_a_spec_is_a_difference_in_its_file_and_its_table(tree, monkeypatch):
    specs = tuple(dataclasses.replace(s, description=s.description.replace('gap', 'pause'))
                  if s.name == 'max_gap_s' else s for s in plant_config.PARAMETERS)
    monkeypatch.setattr(plant_config, 'PARAMETERS', specs)
    assert sorted(differences(tree)) == [tree / 'config/plant.yaml', tree / 'docs/sim.md']


def test_the_defaults_stay_as_the_config_files_give_them(tree):
    for node in NODES:
        before = node_parameters(yaml.safe_load((REPO / 'config' / node.config).read_text()),
                                 node.module.NODE_NAME)
        path = tree / 'config' / node.config
        path.write_text(path.read_text().replace('\n    # ', '\n    #  '))     # comments only
        main(['--root', str(tree)])
        assert node_parameters(yaml.safe_load(path.read_text()),
                               node.module.NODE_NAME) == before
        assert path.read_text() == (REPO / 'config' / node.config).read_text()


def test_a_spec_without_a_default_or_a_default_without_a_spec_is_one_line(tree, monkeypatch):
    path = tree / 'config/plant.yaml'
    path.write_text(path.read_text().replace('    max_gap_s: 1.0\n', '    max_gapp_s: 1.0\n'))
    with pytest.raises(DocsError) as error:
        generated(tree)
    assert str(error.value) == ('config/plant.yaml: no default for max_gap_s (add the key with '
                                'its value); max_gapp_s not in '
                                'primary_controller.control.plant_config.PARAMETERS')


def test_a_table_needs_its_markers(tree, capsys):
    path = tree / 'docs/sim.md'
    path.write_text(path.read_text().replace('<!-- /parameters:plant -->\n', ''))
    assert main(['--check', '--root', str(tree)]) == 2
    assert capsys.readouterr().err == ('parameter_docs: docs/sim.md: expected one '
                                       '<!-- parameters:plant --> ... <!-- /parameters:plant --> '
                                       'block\n')


def test_a_table_row_says_default_meaning_range_and_whether_it_is_read_only():
    node = NODES[0]
    rows = render_table(node, parameter_docs.read_defaults(REPO, node)).splitlines()
    (rate,) = [row for row in rows if row.startswith('| `rate_hz` |')]
    assert rate == ('| `rate_hz` | `1000.0` | Rate of the joint_states / dynamics stream and of '
                    'the planned samples, Hz. In [1, 10000]; read-only. |')
    (tolerance,) = [row for row in rows if row.startswith('| `start_tolerance` |')]
    assert tolerance.endswith('In [1e-9, 1]; settable at run time (ros2 param set). |')
    (topics,) = [row for row in NODES[1].module.PARAMETERS if row.name == 'topics']
    assert '\\* matches' in render_table(NODES[1], parameter_docs.read_defaults(REPO, NODES[1]))
    assert '* matches' in topics.description         # markdown: not an emphasis
    assert rows[-1].startswith('| `joint_limits.NAME.KEY` | | ')


def test_the_trajectory_documentation_says_what_the_default_fields_carry():
    """The default joint_trajectory_fields have no effort: no text says the points carry Q."""
    defaults = controller_config.default_parameters()
    assert 'effort' not in defaults['joint_trajectory_fields']
    text = {s.name: s.description for s in controller_config.PARAMETERS}
    assert 'effort = Q' not in text['joint_trajectory_topic']
    assert '(= Q, not in the default)' in text['joint_trajectory_fields']
