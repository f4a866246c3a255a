# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
Parameters of the nodes as data: a `ParamSpec` each, defaults from the config YAML, the checks.

Each node lists its parameters as `ParamSpec`s (description, range or choices, read-only) in
one place; their defaults are the `ros__parameters` of the node's installed config file
(config/paper_2dof.yaml, config/recorder.yaml), which a test holds one to one against the
specs. A bad value is one line naming the parameter and the value (`ConfigError`). No rclpy:
`ros.parameters` declares them on a node.
"""
from dataclasses import dataclass
import math

import numpy as np
import yaml

from ..paths import config_file


class ConfigError(ValueError):
    """A parameter has a value the node cannot use; the message names parameter and value."""


@dataclass(frozen=True)
class ParamSpec:
    """
    One parameter.

    What it means, its range (low, high) or choices, whether it is fixed at start-up (read_only),
    whether it takes values of any type (dynamic_typing), and for a list the type of its items
    (array: 'string', 'double' or 'integer'; typed even when empty).
    """

    name: str
    description: str
    read_only: bool = True
    low: float = None
    high: float = None
    choices: tuple = ()
    dynamic_typing: bool = False
    array: str = None


def config_defaults(file_name, node_name):
    """Return the ros__parameters of node_name in the installed config file file_name (flat)."""
    with open(config_file(file_name), encoding='utf-8') as f:
        return node_parameters(yaml.safe_load(f), node_name)


def node_parameters(document, node_name, any_namespace=False):
    """
    Return the ros__parameters a params file gives a node named node_name, flattened.

    Of the sections that match the node in the root namespace (`/**/NAME`, `NAME`, `/NAME`,
    `/**`, as rcl matches them; later ones win, as in rcl), or in any namespace
    (`/left/NAME` too), nested maps as dotted names ({'payload': {'mass': 1.0}} ->
    {'payload.mass': 1.0}); {} when none matches.
    """
    def applies(key):
        if any_namespace:
            return str(key).rstrip('/').rpartition('/')[2] in (node_name, '*', '**')
        return section_matches(key, '/' + node_name)
    out = {}
    for key, section in (document or {}).items():
        if isinstance(section, dict) and applies(key):
            out.update(flat_parameters(section.get('ros__parameters') or {}))
    return out


def flat_parameters(mapping, prefix=''):
    """Return {'a.b': v} of {'a': {'b': v}} (a params file's nested maps, as ROS reads them)."""
    out = {}
    for key, value in mapping.items():
        if isinstance(value, dict):
            out.update(flat_parameters(value, f'{prefix}{key}.'))
        else:
            out[f'{prefix}{key}'] = value
    return out


def section_matches(key, node_fqn):
    """
    Return True if a params file section key applies to the node node_fqn (/ns/name).

    rcl's rules: a key is a fully qualified name (a relative one is in the root namespace);
    `*` matches one name level, `**` any number of levels, zero included.
    """
    def match(pattern, parts):
        if not pattern:
            return not parts
        if pattern[0] == '**':
            return any(match(pattern[1:], parts[i:]) for i in range(len(parts) + 1))
        return bool(parts) and pattern[0] in ('*', parts[0]) and match(pattern[1:], parts[1:])
    return match(str(key).strip('/').split('/'), node_fqn.strip('/').split('/'))


def unmatched_params_files(args, node_fqn):
    """
    Return a WARN line for each --params-file of args none of whose sections applies to node_fqn.

    The installed files' sections are `/**/NAME` (any namespace); a file whose sections name the
    node in another namespace (`primary_controller:` for a node in /left) is ignored by rcl
    without a word: the node would run on its defaults.
    """
    files = [args[i + 1] for i, arg in enumerate(args[:-1]) if arg == '--params-file']
    lines = []
    for path in files:
        try:
            with open(path, encoding='utf-8') as f:
                document = yaml.safe_load(f)
        except (OSError, yaml.YAMLError):
            continue      # rcl read it (or refused it) already
        keys = [str(k) for k, v in (document or {}).items() if isinstance(v, dict)]
        if not any(section_matches(key, node_fqn) for key in keys):
            name = node_fqn.rpartition('/')[2]
            lines.append(f'params file {path}: no section applies to this node ({node_fqn}): '
                         f'its sections are {", ".join(keys) or "none"}; its parameters are '
                         f'ignored (write /**/{name}: to match in any namespace)')
    return lines


def finite_number(name, value, low=0.0):
    """Return value as a float if it is a finite number >= low, else raise ConfigError."""
    if isinstance(value, bool) or not isinstance(value, (int, float)) or \
            not math.isfinite(value) or value < low:
        raise ConfigError(f'parameter {name}={value!r}: must be a finite number >= {low:g}')
    return float(value)


def string_list(name, value):
    """Return a list-of-strings parameter ([] for an unset or empty one), or raise."""
    if value is None or (isinstance(value, (list, tuple, bytes)) and len(value) == 0):
        return []
    if not isinstance(value, (list, tuple)) or not all(isinstance(v, str) for v in value):
        raise ConfigError(f'parameter {name}={value!r}: expected a list of strings')
    return list(value)


def number_list(name, value, count=None):
    """Return a list-of-numbers parameter as a float array (count values if given), or raise."""
    try:
        out = np.array([float(v) for v in value], dtype=float)
    except (TypeError, ValueError):
        raise ConfigError(f'parameter {name}={value!r}: expected a list of numbers') from None
    if not np.all(np.isfinite(out)):
        raise ConfigError(f'parameter {name}={list(value)!r}: values must be finite')
    if count is not None and out.size != count:
        raise ConfigError(f'parameter {name}={list(value)!r}: expected {count} values')
    return out
