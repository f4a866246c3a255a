"""
Parameters of the nodes, declared one way: a `ParamSpec` each, defaults from the config YAML.

Each node lists its parameters as `ParamSpec`s (description, range or choices, read-only) in
one place; their defaults are the `ros__parameters` of the node's installed config file
(config/paper_2dof.yaml, config/recorder.yaml), which a test holds one to one against the
specs. A bad value is one line naming the parameter and the value (`ConfigError`).
"""
from dataclasses import dataclass
import math

import numpy as np
import yaml
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.exceptions import (InvalidParameterTypeException, InvalidParameterValueException,
                              ParameterAlreadyDeclaredException, ParameterException)
from rclpy.parameter import Parameter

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


def descriptor(spec, default):
    """Return the ParameterDescriptor of spec (the range typed after the default's type)."""
    out = ParameterDescriptor(name=spec.name, description=spec.description,
                              read_only=spec.read_only, dynamic_typing=spec.dynamic_typing)
    if spec.array:
        out.type = ARRAY_TYPES[spec.array][0].value
    if spec.choices:
        out.additional_constraints = 'one of: ' + ', '.join(spec.choices)
    if spec.low is not None and isinstance(default, int) and not isinstance(default, bool):
        out.integer_range = [IntegerRange(from_value=int(spec.low), to_value=int(spec.high),
                                          step=1)]
    elif spec.low is not None:
        out.floating_point_range = [FloatingPointRange(from_value=float(spec.low),
                                                       to_value=float(spec.high), step=0.0)]
    return out


def _expected(spec, default, given, error):
    """Return what a refused value should have been: its type (range) and, if so, the slip."""
    within = f' in [{spec.low:g}, {spec.high:g}]' if spec.low is not None else ''
    if isinstance(error, InvalidParameterTypeException):
        kinds = {bool: 'true or false', str: 'a string', int: 'an integer',
                 float: 'a floating-point number', list: 'a list'}
        text = f'expected {kinds.get(type(default), type(default).__name__)}{within}'
        integer = isinstance(given, int) and not isinstance(given, bool)
        if isinstance(default, float) and integer:
            text += f', got the integer {given} (write {given}.0)'
        return text
    if within:
        return f'expected a value{within}'
    return str(error)


def declare(node, specs, defaults):
    """Declare every spec on node with its default; return {name: value}, or raise ConfigError."""
    overrides = getattr(node, '_parameter_overrides', {})
    values = {}
    for spec in specs:
        default = defaults[spec.name]
        try:
            if spec.array:
                values[spec.name] = _declare_array(node, spec, default, overrides)
            else:
                values[spec.name] = node.declare_parameter(spec.name, default,
                                                           descriptor(spec, default)).value
        except (ParameterException, InvalidParameterTypeException,
                InvalidParameterValueException) as error:
            given = overrides[spec.name].value if spec.name in overrides else '?'
            raise ConfigError(f'parameter {spec.name}={given!r}: '
                              f'{_expected(spec, default, given, error)}') from None
        if spec.choices and values[spec.name] not in spec.choices:
            raise ConfigError(f'parameter {spec.name}={values[spec.name]!r}: expected one of '
                              f'{", ".join(spec.choices)}')
    return values


# ParamSpec.array: (the ROS type, what its items are, the Python types an item may have)
ARRAY_TYPES = {
    'string': (Parameter.Type.STRING_ARRAY, 'strings', (str,)),
    'double': (Parameter.Type.DOUBLE_ARRAY, 'numbers', (int, float)),
    'integer': (Parameter.Type.INTEGER_ARRAY, 'integers', (int,)),
}


def _declare_array(node, spec, default, overrides):
    """
    Declare a list parameter typed as spec.array, empty or not; return its value (a list).

    rclpy types an empty list as a byte array, and declare_parameter(name, Parameter.Type.X)
    leaves the parameter uninitialized, which makes `ros2 param get` and `ros2 param dump` fail;
    so the typed Parameter is declared as Node.declare_parameters itself declares it. A params
    file's or -p's `[]` reaches rclpy untyped (NOT_SET): it means []. Integers are accepted for
    a list of numbers ([0, 1] for [0.0, 1.0]).
    """
    ros_type, items, item_types = ARRAY_TYPES[spec.array]
    value = list(default)
    if spec.name in overrides:
        given = overrides[spec.name]
        value = [] if given.type_ == Parameter.Type.NOT_SET else given.value
        if not isinstance(value, (list, tuple)) or isinstance(value, str) or not all(
                isinstance(v, item_types) and not isinstance(v, bool) for v in value):
            raise ConfigError(f'parameter {spec.name}={given.value!r}: expected a list of '
                              f'{items} ([] for none)')
    value = [float(v) for v in value] if spec.array == 'double' else list(value)
    if spec.name in node._parameters:
        raise ParameterAlreadyDeclaredException([spec.name])
    node._declare_parameter_common([Parameter(spec.name, ros_type, value)],
                                   {spec.name: descriptor(spec, default)})
    return value


def declare_prefixed(node, prefix, description):
    """
    Declare the parameters given as prefix.REST (params file, -p) and return {REST: value}.

    The names are only known from the overrides: rclpy keeps those of undeclared names in
    Node._parameter_overrides and has no public accessor for them
    (automatically_declare_parameters_from_overrides would declare every name, typos included,
    without descriptors).
    """
    overrides = getattr(node, '_parameter_overrides', {})
    values = {}
    for name in sorted(overrides):
        if name.startswith(prefix + '.'):
            spec = ParamSpec(name, description, dynamic_typing=True)
            values[name[len(prefix) + 1:]] = node.declare_parameter(
                name, overrides[name].value, descriptor(spec, None)).value
    return values


# Parameters a node has without declaring them itself, or that ROS tools put in params files.
BUILT_IN = ('use_sim_time', 'start_type_description_service')
BUILT_IN_PREFIXES = ('qos_overrides.',)


def unknown_parameters(node, specs, prefixes=()):
    """
    Return one line naming the given parameters that nothing declares, or ''.

    Given: in a params file under this node's name, or with -p (rclpy's overrides); each with
    the closest declared name when there is one ("gravty (did you mean gravity?)"). prefixes:
    the families declared as they are found (locked_joint_positions.NAME, ...).
    """
    import difflib
    names = [spec.name for spec in specs]
    unknown = []
    for name in sorted(getattr(node, '_parameter_overrides', {})):
        if (name in names or name in BUILT_IN or name.startswith(BUILT_IN_PREFIXES)
                or any(name.startswith(prefix + '.') for prefix in prefixes)):
            continue
        close = difflib.get_close_matches(name, names + [p + '.NAME' for p in prefixes], 1, 0.6)
        unknown.append(f'{name} (did you mean {close[0]}?)' if close else name)
    if not unknown:
        return ''
    return (f'unknown parameter{"s" if len(unknown) > 1 else ""} {", ".join(unknown)}: '
            'ignored (`ros2 param list` shows what this node takes)')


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
