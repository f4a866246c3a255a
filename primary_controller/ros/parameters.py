# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
Declaring the nodes' parameters on an rclpy node: descriptors, typed lists, prefixed families.

The specs and their checks are rclpy-free (`control.parameters`); this module turns them into
declared parameters and says which given ones nothing declares.
"""
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.exceptions import (InvalidParameterTypeException, InvalidParameterValueException,
                              ParameterAlreadyDeclaredException, ParameterException)
from rclpy.parameter import Parameter

from ..control.parameters import ConfigError, ParamSpec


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

    Given: in a params file under this node's name, or with -p (rclpy's overrides hold both);
    each with the closest declared name when there is one ("gravty (did you mean gravity?)",
    "locked_joint_position.j1 (did you mean locked_joint_positions.j1?)"). prefixes: the
    families declared as they are found (locked_joint_positions.NAME, ...).
    """
    names = [spec.name for spec in specs]
    unknown = []
    for name in sorted(getattr(node, '_parameter_overrides', {})):
        if (name in names or name in BUILT_IN or name.startswith(BUILT_IN_PREFIXES)
                or any(name.startswith(prefix + '.') for prefix in prefixes)):
            continue
        close = closest_name(name, names, prefixes)
        unknown.append(f'{name} (did you mean {close}?)' if close else name)
    if not unknown:
        return ''
    return (f'unknown parameter{"s" if len(unknown) > 1 else ""} {", ".join(unknown)}: '
            'ignored (`ros2 param list` shows what this node takes)')


def closest_name(name, names, prefixes=()):
    """Return the declared name, or family member PREFIX.REST, closest to name; or None."""
    import difflib
    close = difflib.get_close_matches(name, names, 1, 0.6)
    if close:
        return close[0]
    head, dot, rest = name.partition('.')
    close = difflib.get_close_matches(head, list(prefixes), 1, 0.6) if dot else []
    if close:
        return f'{close[0]}.{rest}'
    close = difflib.get_close_matches(name, [p + '.NAME' for p in prefixes], 1, 0.6)
    return close[0] if close else None
