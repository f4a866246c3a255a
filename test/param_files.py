# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""Test helper: a node's config/*.yaml mirrors its declared parameters (ParamSpecs)."""
import yaml

from conftest import REPO
from primary_controller.control.parameters import node_parameters


def assert_config_mirrors(module, file_name, node_name):
    """
    Assert config/file_name holds module.PARAMETERS, each key commented, as its defaults.

    Every spec has a description, and a default within its choices.
    """
    path = REPO / 'config' / file_name
    document = yaml.safe_load(path.read_text())
    assert list(document) == [f'/**/{node_name}']     # applies in any namespace
    params = node_parameters(document, node_name)
    assert set(params) == {p.name for p in module.PARAMETERS}
    assert module.default_parameters() == params
    text = path.read_text().splitlines()
    for name in params:
        leaf = name.rpartition('.')[2]      # payload.mass: the line 'mass:' of payload's map
        (index,) = [i for i, line in enumerate(text) if line.strip().startswith(f'{leaf}:')
                    and (leaf == name or any(t.strip() == name.partition('.')[0] + ':'
                                             for t in text[:i]))][:1]
        assert text[index - 1].strip().startswith('#'), name     # a comment per key
    for spec in module.PARAMETERS:
        assert spec.description and (not spec.choices or params[spec.name] in spec.choices)
