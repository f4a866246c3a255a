# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
The parameter documentation written from the `PARAMETERS` tables: config/*.yaml and the tables.

Each node's ParamSpecs (controller, recorder, plant) are the one source of what a parameter
means, its range or choices and whether it is read-only: this writes the comment lines of the
node's config file (its defaults kept as they are) and its table in README.md or docs/*.md,
between the marker lines `<!-- parameters:KEY -->` and `<!-- /parameters:KEY -->`. Run
`python -m primary_controller.control.parameter_docs` (`make docs`) after changing a spec or a
default; `--check` writes nothing and exits 1 naming the files that differ (a test runs it).
"""
import argparse
from dataclasses import dataclass
import difflib
from pathlib import Path
import re
import sys
import textwrap

import yaml

from . import controller_config, plant_config, recorder_config
from .parameters import node_parameters

WIDTH = 99
ROOT = Path(__file__).resolve().parents[2]     # the source tree (an editable install)


@dataclass(frozen=True)
class NodeDocs:
    """Where one node's parameters are documented: its config file and its table's document."""

    key: str             # the markers' name: <!-- parameters:KEY -->
    module: object       # the config module: PARAMETERS, PREFIXED_PARAMETERS, NODE_NAME
    config: str          # config/NAME.yaml: the defaults
    document: str        # the file holding the table
    header: tuple        # the config file's first comment lines


NODES = (
    NodeDocs('controller', controller_config, 'paper_2dof.yaml', 'README.md', (
        "Parameters of the primary_controller node for the paper's 2-DOF arm (Badoiu, fig. 2).",
        "This file is the node's default when no --params-file is given; every key is a "
        'ParamSpec of primary_controller/control/controller_config.py (PARAMETERS), one to '
        'one. The comments are written from those specs by `make docs`: edit the specs, not '
        'the comments.')),
    NodeDocs('recorder', recorder_config, 'recorder.yaml', 'docs/recorder.md', (
        'Parameters of the MCAP recorder (executable recorder_node, node mcap_recorder); see '
        'docs/recorder.md.',
        'Every key is a ParamSpec of primary_controller/control/recorder_config.py '
        '(PARAMETERS), one to one; set them here or with --ros-args -p NAME:=VALUE at '
        'start-up. The comments are written from those specs by `make docs`: edit the specs, '
        'not the comments.')),
    NodeDocs('plant', plant_config, 'plant.yaml', 'docs/sim.md', (
        'Parameters of the MuJoCo plant (executable plant_node, node plant); see docs/sim.md.',
        'Every key is a ParamSpec of primary_controller/control/plant_config.py (PARAMETERS), '
        'one to one; set them here or with --ros-args -p NAME:=VALUE at start-up. The '
        'comments are written from those specs by `make docs`: edit the specs, not the '
        'comments.')),
)

# A family of parameters given as a map (PREFIX.NAME), as a params file writes it.
FAMILY_NAMES = {'joint_limits': 'joint_limits.NAME.KEY'}
FAMILY_EXAMPLES = {
    'locked_joint_positions': ('locked_joint_positions:', '  panda_finger_joint1: 0.02'),
    'joint_limits': ('joint_limits:', '  panda_joint1:', '    max_velocity: 2.0'),
}
# What one config file's default means (not the parameter's meaning: that is the spec's).
DEFAULT_NOTES = {
    ('paper_2dof.yaml', 'motor_inertias'): 'The paper: I_m1 = 1.8e-2, I_m2 = 4.7605e-2.',
    ('paper_2dof.yaml', 'initial_positions'): 'The paper: [0, pi/2] puts O_s at (0.5, 0.3) m.',
    ('recorder.yaml', 'topics'): (
        "The defaults: primary_controller/*: the controller's topics (its joint_states with the "
        'torques, robot_description, planned_path, dynamics, model_parameters); joint_states and '
        "robot_description: a bring-up's own (joint_state_broadcaster's measured state), when "
        "one runs; plant/*: the MuJoCo plant's outputs (plant_node), when one runs; "
        "/diagnostics: the controller's status and the stream's health."),
}


class DocsError(ValueError):
    """A config file and the specs cannot be documented together (one line: what to fix)."""


def number(value):
    """Return a bound as written: 1000000, 0.001, 1e-9."""
    if float(value).is_integer() and abs(value) < 1e12:
        return str(int(value))
    return re.sub(r'e([+-])0*(\d)', lambda m: 'e' + m[1].lstrip('+') + m[2], f'{value:g}')


def facts(spec):
    """Return what a spec says besides its meaning: range or choices, read-only."""
    out = []
    if spec.low is not None:
        out.append(f'in [{number(spec.low)}, {number(spec.high)}]')
    if spec.choices:
        out.append('one of: ' + ', '.join(spec.choices))
    out.append('read-only' if spec.read_only else 'settable at run time (ros2 param set)')
    return out


def sentence(text):
    """Return text with a final full stop, capitalized unless it starts with a name (per_run)."""
    text = text.strip()
    first = text.split(' ', 1)[0]
    if not any(char in first for char in '_/.'):
        text = text[:1].upper() + text[1:]
    return text if text.endswith(('.', '?', '!')) else text + '.'


def spec_text(spec):
    """Return the whole documentation of a spec: its meaning, then its facts."""
    return f'{sentence(spec.description)} {sentence("; ".join(facts(spec)))}'


def family_name(prefix):
    """Return how the parameters of a family are named: locked_joint_positions.NAME."""
    return FAMILY_NAMES.get(prefix, f'{prefix}.NAME')


def family_text(prefix, description):
    """Return the documentation of a parameter family (read-only, given as a map)."""
    return (f'{sentence(description)} Given as a map under {prefix}: in a params file, or as -p '
            f'{family_name(prefix)}:=VALUE; read-only.')


def yaml_value(value):
    """Return a default as one line of YAML flow style (lists as [a, b])."""
    text = yaml.safe_dump(value, default_flow_style=True, width=float('inf'))
    return text.removesuffix('\n...\n').rstrip('\n')


def comment(text, indent):
    """Return text as comment lines at indent (wrapped to WIDTH)."""
    prefix = ' ' * indent + '# '
    return textwrap.wrap(text, WIDTH, initial_indent=prefix, subsequent_indent=prefix,
                         break_long_words=False, break_on_hyphens=False)


def read_defaults(root, node):
    """Return {name: default} of node's config file under root, checked against its specs."""
    path = Path(root) / 'config' / node.config
    document = yaml.safe_load(path.read_text(encoding='utf-8'))
    values = node_parameters(document, node.module.NODE_NAME)
    names = [spec.name for spec in node.module.PARAMETERS]
    missing = [name for name in names if name not in values]
    extra = [name for name in values if name not in names]
    if missing or extra:
        raise DocsError(f'config/{node.config}: ' + '; '.join(
            ([f'no default for {", ".join(missing)} (add the key with its value)']
             if missing else []) +
            ([f'{", ".join(extra)} not in {node.module.__name__}.PARAMETERS']
             if extra else [])))
    return values


def render_yaml(node, defaults):
    """Return the text of node's config file: the header, each key under its documentation."""
    name = node.module.NODE_NAME
    lines = [line for text in node.header for line in comment(text, 0)]
    lines += [f'/**/{name}:', '  ros__parameters:']
    group = None
    for spec in node.module.PARAMETERS:
        prefix, _, leaf = spec.name.rpartition('.')
        if prefix != group and prefix:
            if any(line == f'    {prefix}:' for line in lines):
                raise DocsError(f'{node.module.__name__}.PARAMETERS: the {prefix}.* parameters '
                                'must be listed together')
            lines.append(f'    {prefix}:')
        group = prefix
        indent = 6 if prefix else 4
        lines += comment(spec_text(spec), indent)
        note = DEFAULT_NOTES.get((node.config, spec.name))
        if note:
            lines += comment(note, indent)
        lines.append(f'{" " * indent}{leaf}: {yaml_value(defaults[spec.name])}')
    for prefix, description in getattr(node.module, 'PREFIXED_PARAMETERS', {}).items():
        lines += comment(f'{family_name(prefix)}, not set in this file. '
                         + family_text(prefix, description) + ' E.g.:', 4)
        lines += [f'    #   {line}' for line in FAMILY_EXAMPLES.get(prefix, ())]
    text = '\n'.join(lines) + '\n'
    if node_parameters(yaml.safe_load(text), name) != defaults:    # the defaults kept as they are
        raise DocsError(f'config/{node.config}: the defaults do not survive being written again')
    return text


def markdown(text):
    """Return text safe in a Markdown table cell (no emphasis, no pipe, no HTML)."""
    for char, escaped in (('\\', '\\\\'), ('|', '\\|'), ('*', '\\*'), ('<', '&lt;'),
                          ('>', '&gt;')):
        text = text.replace(char, escaped)
    return text


def render_table(node, defaults):
    """Return the Markdown table of node's parameters: name, default, meaning."""
    lines = ['| name | default | meaning |', '|---|---|---|']
    for spec in node.module.PARAMETERS:
        lines.append(f'| `{spec.name}` | `{yaml_value(defaults[spec.name])}` | '
                     f'{markdown(spec_text(spec))} |')
    for prefix, description in getattr(node.module, 'PREFIXED_PARAMETERS', {}).items():
        lines.append(f'| `{family_name(prefix)}` | | '
                     f'{markdown(family_text(prefix, description))} |')
    return '\n'.join(lines) + '\n'


def markers(key):
    """Return the opening and closing marker lines of a table."""
    return f'<!-- parameters:{key} -->', f'<!-- /parameters:{key} -->'


def with_table(text, node, table, path):
    """Return the document text with node's table between its markers (DocsError without)."""
    begin, end = markers(node.key)
    pattern = re.compile(re.escape(begin) + r'\n.*?' + re.escape(end), re.S)
    if len(pattern.findall(text)) != 1:
        raise DocsError(f'{path}: expected one {begin} ... {end} block')
    return pattern.sub(lambda _: f'{begin}\n{table}{end}', text)


def generated(root=ROOT):
    """Return {path: text} of every file as the specs write it (from the files under root)."""
    root = Path(root)
    out = {}
    for node in NODES:
        defaults = read_defaults(root, node)
        out[root / 'config' / node.config] = render_yaml(node, defaults)
        path = root / node.document
        text = out.get(path) or path.read_text(encoding='utf-8')
        out[path] = with_table(text, node, render_table(node, defaults), node.document)
    return out


def differences(root=ROOT):
    """Return {path: unified diff} of the files that differ from what the specs write."""
    out = {}
    for path, text in generated(root).items():
        current = path.read_text(encoding='utf-8')
        if current != text:
            out[path] = ''.join(difflib.unified_diff(
                current.splitlines(True), text.splitlines(True), str(path), 'generated'))
    return out


def main(argv=None):
    """Write (or with --check compare) the parameter documentation; exit 1 when it differs."""
    parser = argparse.ArgumentParser(prog='parameter_docs', description=__doc__.split('\n')[1])
    parser.add_argument('--check', action='store_true',
                        help='write nothing; exit 1 naming the files that differ')
    parser.add_argument('--root', default=str(ROOT), help='the source tree (default: %(default)s)')
    args = parser.parse_args(argv)
    try:
        if args.check:
            diffs = differences(args.root)
            for path, diff in diffs.items():
                print(f'{path}: differs from the PARAMETERS specs (run make docs)\n{diff}',
                      file=sys.stderr)
            return 1 if diffs else 0
        for path, text in generated(args.root).items():
            if path.read_text(encoding='utf-8') != text:
                path.write_text(text, encoding='utf-8')
                print(f'wrote {path}')
    except DocsError as exc:
        print(f'parameter_docs: {exc}', file=sys.stderr)
        return 2
    return 0


if __name__ == '__main__':
    sys.exit(main())
