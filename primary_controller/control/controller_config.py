# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
The controller's parameters and what they make: the model, the rate, the start configuration.

One `ParamSpec` per parameter (control/parameters.py), defaults in config/paper_2dof.yaml; the
description comes from robot_description, a URDF file or a .xacro (`robot_description`), with
joint limits overridden by joint_limits_file and joint_limits.NAME.KEY, and joints off the chain
locked at locked_joint_positions.NAME (`core.urdf_reduction`). Every bad value is one line
naming the parameter and the value (`ConfigError`).
"""
import math
import os
from dataclasses import dataclass

import numpy as np
import yaml

from ..core.dynamics import check_inertia_matrix
from ..core.errors import ModelError
from ..core.joint_limits import merge_limits
from ..core.urdf import load_chain
from ..paths import config_file
from .parameters import (config_defaults, ConfigError, finite_number, node_parameters,
                         number_list, ParamSpec, string_list)
from .robot_description import read_description, read_joint_limits_file
from .idle_effort import IDLE_EFFORTS
from .stop import stop_time_refusal
from .stream import STOP_COMMANDS

NODE_NAME = 'primary_controller'
STANDARD_GRAVITY = (0.0, 0.0, -9.81)   # m/s^2 in the base frame: a robot's, unless given
DEFAULTS_FILE = 'paper_2dof.yaml'

TRAJECTORY_FIELDS = ('positions', 'velocities', 'accelerations', 'effort')

# Every parameter, in one place; config/paper_2dof.yaml holds the defaults, one to one.
PARAMETERS = (
    ParamSpec('robot_description',
              'URDF text of the robot; when non-empty it wins over robot_description_file'),
    ParamSpec('robot_description_file',
              "path of a URDF file, or package://PKG/PATH (in PKG's share directory); a .xacro "
              "file is expanded by xacro; '' = the installed "
              'share/primary_controller/config/paper_2dof.urdf'),
    ParamSpec('xacro_arguments',
              'arguments NAME:=VALUE of a .xacro robot_description_file, as on the xacro '
              "command line, e.g. ['arm_id:=fr3', 'hand:=true']; [] for none", array='string'),
    ParamSpec('joint_limits_file',
              "a YAML file (path or package://PKG/PATH) shaped like MoveIt's "
              'config/joint_limits.yaml (joint_limits: NAME: has_position_limits, min_position, '
              'max_position, has_velocity_limits, max_velocity, has_effort_limits, max_effort) '
              "whose limits override the URDF's without editing it; joint_limits.NAME.KEY "
              "parameters override the file; '' = none"),
    ParamSpec('base_link',
              'first link of the serial chain in the URDF'),
    ParamSpec('tip_link',
              'last link of the serial chain in the URDF: the end effector whose motion a '
              'request gives'),
    ParamSpec('motor_inertias',
              "rotor inertia of each joint's motor, kg m^2, one per moving joint (eq. (20), "
              '(22): motor i adds I_mi to A_ii); zeros or [] for none', array='double'),
    ParamSpec('gravity',
              'gravity in the base frame, m/s^2, 3 values; [] = not given: [0, 0, 0] for the '
              'built-in paper arm (it moves in the horizontal plane: G = 0), standard gravity '
              '[0, 0, -9.81] along -z of the base frame for any other robot description; the '
              'start-up log says which',
              array='double'),
    ParamSpec('allow_massless_chain',
              'accept a chain on which no moving link carries mass (its torques would be the '
              "motor inertias' I_m q'' alone: a description without <inertial>), for a study of "
              'the motor inertias alone; false: such a description is refused, naming the file'),
    ParamSpec('rate_hz',
              'rate of the joint_states / dynamics stream and of the planned samples, Hz',
              low=1.0, high=10000.0),
    ParamSpec('initial_positions',
              'configuration at start-up and after ~/reset, rad or m, one per joint, within the '
              'joint limits',
              array='double'),
    ParamSpec('start_tolerance',
              "largest distance of a request's start from where the stream holds the arm: the "
              'tip, m, and for chains with 6+ joints its orientation, rad; with '
              'measured_joint_states_topic also the largest distance between the measured state '
              'and the state the stream holds (the tip, m; each joint, rad or m)',
              read_only=False, low=1e-9, high=1.0),
    ParamSpec('max_plan_memory_mb',
              'largest memory one request may need, MB, estimated from its samples (duration x '
              'rate_hz) and the joints before anything is computed (about 2 kB per sample for 2 '
              'joints, 4 kB for 7, responses included: a 600 s plan of the paper arm at 1 kHz '
              'is ~1.3 GB); a larger request is rejected with the estimate',
              read_only=False, low=1.0, high=1e6),
    ParamSpec('max_duration',
              'longest accepted trajectory, s', read_only=False, low=0.001,
              high=86400.0),
    ParamSpec('singularity_threshold',
              'smallest singular value of the task Jacobian allowed along a path (m/rad)',
              read_only=False, low=0.0, high=1.0),
    ParamSpec('spin_margin_us',
              'the stream tick thread waits until this long before each deadline, then spins '
              '(us): a wake-up from a timer comes 50-200 us late on a busy machine, the spin '
              'takes that out, for up to this share of one core (200 us = 20 % at 1 kHz). At '
              'most a quarter of the period is spun; 0 = wait only', low=0.0, high=1000.0),
    ParamSpec('realtime_priority',
              "SCHED_FIFO priority of the stream process's tick thread (node <this node's "
              "name>_stream), 1-99, as ros2_control's controller_manager asks for its "
              'thread_priority; 0 = normal scheduling. When the OS refuses, one warning says '
              'what to configure and the stream runs on normal scheduling',
              low=0, high=99),
    ParamSpec('lock_memory',
              'lock the stream process memory in RAM (mlockall) when realtime_priority > 0'),
    ParamSpec('cpu_affinity',
              'CPUs the stream tick thread may run on, e.g. [1]; [] = any',
              array='integer'),
    ParamSpec('effort_command_topic',
              "each tick's efforts Q as std_msgs/Float64MultiArray on this topic, in "
              'command_joints order, published by the stream process with the other stream '
              'topics on the same tick: point it at the ~/commands topic of an '
              'effort_controllers/JointGroupEffortController (ros2_control), e.g. '
              "/effort_controller/commands; '' = off"),
    ParamSpec('command_joints',
              'joint order of effort_command_topic (chain joint names, as the '
              "JointGroupEffortController's joints parameter lists them); [] = the chain's "
              'joints in order', array='string'),
    ParamSpec('joint_trajectory_topic',
              'each accepted plan once as trajectory_msgs/JointTrajectory on this topic '
              '(header.stamp = t_start; points with time_from_start and the fields '
              'joint_trajectory_fields lists), as joint_trajectory_controller takes it on '
              "~/joint_trajectory, e.g. /joint_trajectory_controller/joint_trajectory; '' = off"),
    ParamSpec('joint_trajectory_fields',
              'the point fields joint_trajectory_topic carries, of positions (required), '
              'velocities, accelerations and effort (= Q, not in the default). '
              'joint_trajectory_controller refuses a trajectory with effort unless its '
              'command_interfaces include effort (then, effort alone: Q is added to its PID '
              'output as feedforward; position and effort: Q is passed to the effort interface)',
              array='string'),
    ParamSpec('joint_trajectory_stride',
              'joint_trajectory_topic carries every this-many-th planned sample and the last',
              low=1, high=1000000),
    ParamSpec('effort_stop_command',
              'the last message on effort_command_topic when the stream ends (the node stops, '
              'or dies and the stream process notices): hold = the holding torque G(q) of the '
              'last published sample (mid-motion too), zero, nan (for hardware that treats NaN '
              'as "no command") or none. A SIGKILL of the stream process sends nothing: the '
              "hardware's own command timeout must act then (README, Feeding ros2_control)",
              dynamic_typing=True),
    ParamSpec('measured_joint_states_topic',
              "the robot's measured state, a sensor_msgs/JointState (joint_state_broadcaster's "
              '/joint_states in a ros2_control bring-up; joints matched by name, others '
              'ignored): each plan starts from it, and is refused when the stream holds a state '
              "farther from it than start_tolerance; ~/reset then holds the measured state. '' "
              '= off: plans start from what the stream holds'),
    ParamSpec('measured_state_max_age_s',
              'a measured state older than this refuses the plan, s',
              read_only=False, low=0.001, high=3600.0),
    ParamSpec('measured_stamp_tolerance_s',
              "the clock offset allowed between a measured state's header.stamp and this "
              'clock, s: a state stamped further ahead, or older by its stamp than '
              'measured_state_max_age_s plus this, refuses the plan (so does stamp 0)',
              read_only=False, low=0.0, high=60.0),
    ParamSpec('autostart',
              'configure and activate at start (a managed node: ros2 lifecycle set NODE '
              'configure, then activate, when false). Activation with '
              'measured_joint_states_topic holds the first fresh measured state; autostart '
              'keeps looking for one'),
    ParamSpec('measured_state_wait_s',
              'with measured_joint_states_topic, how long an activate waits for a fresh '
              'measured state before it is refused with the reason, s',
              low=0.0, high=600.0),
    ParamSpec('stop_time',
              'how long ~/stop takes to bring a running motion to rest, s: from the state of the '
              'first sample not out when the stop takes effect, a deceleration whose velocity '
              'is a cubic (q, its velocity and acceleration continuous), torques from the same '
              'model, shortened when it would leave the position limits; then the hold of the '
              'rest state. Refused (at configure at initial_positions, at a set at the held '
              'state) when a stop from the velocity limits in that time would exceed an effort '
              'limit, naming the shortest that works',
              read_only=False, low=0.001, high=60.0),
    ParamSpec('max_effort_rate',
              'the most a commanded torque may change, N m/s (N/s for a prismatic joint), one '
              'per joint in command_joints order (the chain order when command_joints is '
              'empty); [] = no bound. Every plan is checked over its samples and at its seam '
              '(from the torque held before it: a payload change since shows there) and refused '
              'naming the joint, the time and the rate; a ~/reset that would step the held '
              'torque beyond it is refused; a stop over it is said in its answer',
              array='double'),
    ParamSpec('idle_effort',
              'the idle effort command (while no motion runs): hold = G(q) of the held q; '
              'measured_gravity = G(q) of the newest measured state (gravity compensation of '
              'the arm as it is; needs measured_joint_states_topic and effort_command_topic), '
              'falling back to the hold while none arrived within measured_state_max_age_s '
              '(WARN, /diagnostics); ~/joint_states and ~/dynamics keep the hold'),
    ParamSpec('max_queued_motions',
              'accepted motions not finished, the running one included, at most: a '
              'plan_trajectory whose start stamp is at or after the end of the last accepted '
              'motion, starting at its goal, is queued and runs back to back; one more is '
              'refused naming the bound',
              low=1, high=1000),
    ParamSpec('payload.mass',
              'a payload: a rigid body held by tip_link, added to its inertial, kg; 0 = the '
              'URDF as is. Set with ros2 param set, it takes effect at the next request (plan, '
              'check or reset) and is recorded in ~/model_parameters',
              read_only=False, low=0.0, high=1e6),
    ParamSpec('payload.center_of_mass',
              "the payload's centre of mass in tip_link's frame, m (3 values)",
              read_only=False, array='double'),
    ParamSpec('payload.inertia',
              "the payload's inertia [ixx, iyy, izz, ixy, ixz, iyz] about its centre of mass in "
              "tip_link's axes, kg m^2: positive semi-definite and within the triangle "
              'inequality; zeros when payload.mass is 0', read_only=False,
              array='double'),
    ParamSpec('max_start_delay',
              'latest accepted scheduled start (a non-zero start stamp), s after the request: a '
              'later one is rejected',
              read_only=False, low=0.0, high=86400.0),
    ParamSpec('start_delay',
              'earliest start of a "start now" request after its plan is computed, s: time to '
              'publish the plan (~/planned_path) and answer the caller before the first sample',
              read_only=False, low=0.0, high=10.0),
    ParamSpec('name_check_wait_s',
              'how long a starting controller looks in the ROS graph for a node of its own name '
              '(on another machine; one on this host is refused at once by a lock file), s, '
              'before its stream starts; 0 = one look (a node not discovered by then is not '
              'seen)', low=0.0, high=60.0),
    ParamSpec('stream_stall_s',
              'the watchdog: no tick of the stream for longer than this (s) is a stall: an '
              "ERROR status '<this node's name>: stream' on /diagnostics at once, plans refused "
              'while it lasts, a WARN with the stall count and the longest stall when ticks '
              'come back; takes effect at once',
              read_only=False, low=0.001, high=60.0),
    ParamSpec('max_late_periods',
              'after a stall, a sample whose deadline passed more than this many periods ago is '
              'skipped, not published late (no burst of stale torques): the stream goes on with '
              'the sample due now, on the same grid; the skip is reported on /diagnostics and '
              'the run recorded meanwhile is incomplete. 100 = 0.1 s at 1 kHz',
              low=1, high=1000000),
)
PARAMETER_NAMES = frozenset(spec.name for spec in PARAMETERS)

# Parameter families: maps given as PREFIX.NAME (params file or -p), declared as they are found.
PREFIXED_PARAMETERS = {
    'locked_joint_positions':
        'position (rad or m) at which a joint off the chain is locked; default 0, or the '
        'nearest limit when 0 is outside its limits; mimic joints follow their leader',
    'joint_limits':
        'joint_limits.NAME.KEY (KEY as in joint_limits.yaml: has_position_limits, '
        'min_position, max_position, has_velocity_limits, max_velocity, has_effort_limits, '
        'max_effort) overrides the URDF limit and joint_limits_file',
}


def default_parameters():
    """Return the default parameter values: the ros__parameters of config/paper_2dof.yaml."""
    return config_defaults(DEFAULTS_FILE, NODE_NAME)


@dataclass(frozen=True)
class Config:
    """Validated start-up configuration of the node."""

    model: object
    rate_hz: float
    initial_positions: np.ndarray
    urdf: str
    cpu_affinity: tuple = ()
    command_order: tuple = ()   # chain indices of command_joints
    gravity_note: str = 'given'   # how the gravity in use was chosen (the start-up log says it)
    trajectory_fields: tuple = ('positions', 'velocities', 'accelerations')
    stop_command: str = 'hold'
    max_effort_rate: np.ndarray = None   # (n,) N m/s per chain joint (inf: unbounded); None
    idle_effort: str = 'hold'            # or 'measured_gravity' (control.idle_effort)


def config_from_file(params_file=None):
    """
    Return the `Config` the node starts with from a params file, without ROS.

    params_file: a path whose primary_controller ros__parameters override the defaults (None:
    the defaults, config/paper_2dof.yaml: the paper's arm); nested maps are read as the node
    reads them (locked_joint_positions.NAME, joint_limits.NAME.KEY). The one way the package's
    tools and tests build a robot's model as the controller would.
    """
    given = {}
    if params_file is not None:
        with open(params_file, encoding='utf-8') as f:
            given = node_parameters(yaml.safe_load(f), NODE_NAME, any_namespace=True)
    values = {**default_parameters(), **given}

    def prefixed(prefix):
        return {k[len(prefix) + 1:]: v for k, v in values.items() if k.startswith(prefix + '.')}
    return load_config(values.__getitem__, prefixed)


def _nested(flat):
    """Return {'a': {'b': v}} of {'a.b': v} (joint_limits.NAME.KEY parameters)."""
    out = {}
    for key, value in flat.items():
        name, _, rest = key.rpartition('.')
        out.setdefault(name, {})[rest] = value
    return out


def load_config(get, prefixed=lambda prefix: {}):
    """
    Return the `Config` from a parameter getter get(name) -> value, or raise ConfigError.

    prefixed(prefix) -> {rest: value} of the parameters given as prefix.rest (the maps
    locked_joint_positions.NAME and joint_limits.NAME.KEY).
    """
    locked = prefixed('locked_joint_positions')
    inline_limits = prefixed('joint_limits')

    def value_of(parameter):
        for prefix, values in (('locked_joint_positions.', locked),
                               ('joint_limits.', inline_limits)):
            if parameter.startswith(prefix) and parameter[len(prefix):] in values:
                return values[parameter[len(prefix):]]
        return get(parameter) if parameter in PARAMETER_NAMES else _NO_VALUE

    source = ['robot_description']     # what a ModelError about the description is said of
    try:
        urdf = _description(get, source)
        limits = _limits(get, inline_limits)
        rate = float(get('rate_hz'))
        if not (math.isfinite(rate) and 1.0 <= rate <= 10000.0):
            raise ConfigError(f'parameter rate_hz={rate!r}: must be in [1, 10000] Hz')
        motor = number_list('motor_inertias', get('motor_inertias') or [])
        gravity, gravity_note = _gravity(get('gravity'), urdf)
        model = load_chain(urdf, get('base_link'), get('tip_link'),
                           motor if motor.size else None, gravity, locked, limits)
        _check_mass(model, source[0], get('allow_massless_chain'))
        q0 = _initial_positions(get('initial_positions'), model)
        check_inertia_matrix(model, q0)
    except ModelError as exc:
        if exc.parameter is None:    # about the description: str() names the element
            raise ConfigError(f'{source[0]}: {exc}') from None
        value = value_of(exc.parameter)
        if value is _NO_VALUE:
            raise ConfigError(f'parameter {exc.parameter}: {exc.reason}') from None
        if exc.parameter == 'initial_positions':
            value = [float(v) for v in value]
        raise ConfigError(f'parameter {exc.parameter}={value!r}: {exc.reason}') from None
    for key in ('start_tolerance', 'max_duration', 'singularity_threshold', 'start_delay',
                'spin_margin_us', 'max_start_delay', 'max_plan_memory_mb', 'stream_stall_s',
                'measured_stamp_tolerance_s', 'name_check_wait_s', 'stop_time',
                'measured_state_wait_s'):
        finite_number(key, get(key))
    too_short = stop_time_refusal(model, q0, float(get('stop_time')), rate, 'initial_positions')
    if too_short:
        raise ConfigError(f'parameter {too_short}')
    order = command_order(model, string_list('command_joints', get('command_joints')))
    return Config(model, rate, q0, urdf, cpu_set('cpu_affinity', get('cpu_affinity')), order,
                  gravity_note, trajectory_fields(get('joint_trajectory_fields')),
                  stop_command(get('effort_stop_command')),
                  effort_rate_bound(model, order, get('max_effort_rate')),
                  idle_effort(get('idle_effort'), get('measured_joint_states_topic'),
                              get('effort_command_topic')))


def effort_rate_bound(model, order, value):
    """Return max_effort_rate per chain joint (inf: unbounded), None for [], or ConfigError."""
    rates = number_list('max_effort_rate', value or [])
    if not rates.size:
        return None
    if rates.size != len(order) or not np.all(np.isfinite(rates) & (rates > 0)):
        names = [model.joint_names[i] for i in order]
        raise ConfigError(f'parameter max_effort_rate={rates.tolist()!r}: expected {len(order)} '
                          f'rates > 0, N m/s, one per joint of {names} ([] = no bound)')
    bound = np.full(model.n, np.inf)
    bound[list(order)] = rates
    return bound


def idle_effort(value, measured_topic, effort_topic):
    """Return idle_effort, one of IDLE_EFFORTS; measured_gravity needs both topics."""
    if value not in IDLE_EFFORTS:
        raise ConfigError(f'parameter idle_effort={value!r}: expected one of '
                          f'{", ".join(IDLE_EFFORTS)}')
    for topic, name in ((measured_topic, 'measured_joint_states_topic'),
                        (effort_topic, 'effort_command_topic')):
        if value == 'measured_gravity' and not topic:
            raise ConfigError(f"parameter idle_effort='measured_gravity': needs {name} (it is "
                              "'')")
    return value


def stop_command(value):
    """Return effort_stop_command as one of STOP_COMMANDS, or raise (YAML reads nan a number)."""
    if isinstance(value, float) and math.isnan(value):
        return 'nan'
    if value not in STOP_COMMANDS:
        raise ConfigError(f'parameter effort_stop_command={value!r}: expected one of '
                          f'{", ".join(STOP_COMMANDS)}')
    return value


def trajectory_fields(value):
    """Return the point fields of joint_trajectory_topic (joint_trajectory_fields), or raise."""
    fields = string_list('joint_trajectory_fields', value)
    unknown = [f for f in fields if f not in TRAJECTORY_FIELDS]
    if unknown or not fields or len(set(fields)) < len(fields):
        raise ConfigError(f'parameter joint_trajectory_fields={fields!r}: expected some of '
                          f'{", ".join(TRAJECTORY_FIELDS)}, each once')
    if 'positions' not in fields:
        raise ConfigError(f'parameter joint_trajectory_fields={fields!r}: positions are '
                          'required (joint_trajectory_controller refuses points without them)')
    return tuple(fields)


def _description(get, source):
    """Return the URDF text of robot_description or robot_description_file (source[0]: which)."""
    urdf = get('robot_description')
    xacro_arguments = string_list('xacro_arguments', get('xacro_arguments'))
    if urdf:
        if xacro_arguments:
            raise ModelError('given, but robot_description is URDF text, not a .xacro file',
                             'xacro_arguments')
        return urdf
    path = get('robot_description_file') or str(config_file('paper_2dof.urdf'))
    source[0] = f'robot_description_file={path!r}'
    return read_description(path, xacro_arguments)


def _limits(get, inline_limits):
    """Return the joint_limits overrides: joint_limits_file's, then joint_limits.NAME.KEY's."""
    limits = {}
    if get('joint_limits_file'):
        limits = read_joint_limits_file(get('joint_limits_file'))
    return merge_limits(limits, _nested(inline_limits))


def _gravity(value, urdf):
    """
    Return (gravity (3,) m/s^2, how it was chosen) of the gravity parameter.

    Given: as given. Not given ([]): [0, 0, 0] for the built-in paper arm (fig. 2 moves in the
    horizontal plane), standard gravity [0, 0, -9.81] along -z of the base frame for any other
    robot: a description of a real arm never silently gets G = 0.
    """
    if value is not None and len(value):
        return number_list('gravity', value, 3), 'given'
    if urdf == config_file('paper_2dof.urdf').read_text(encoding='utf-8'):
        return np.zeros(3), ('not given: 0 for the paper arm, which moves in the horizontal '
                             'plane')
    return np.array(STANDARD_GRAVITY), ('not given: standard gravity along -z of the base '
                                        'frame; give gravity for another direction or none')


def _check_mass(model, source, allowed):
    """Refuse a chain on which no moving link carries mass, unless allow_massless_chain."""
    if allowed or np.any(model.masses > 0.0):
        return
    raise ConfigError(
        f'{source}: no link that moves with the chain {model.base_link!r} -> '
        f'{model.tip_link!r} carries mass ({", ".join(model.link_names)} and what is folded '
        'into them have no <inertial> with a mass > 0): the torques would be the motor '
        "inertias' I_m q'' alone. Add each link's <inertial> (mass, origin, inertia) from the "
        "vendor's data, or set allow_massless_chain: true to study the motor inertias alone")


def _initial_positions(value, model):
    """Return initial_positions (n,) rad or m, one per joint, within the limits."""
    q0 = number_list('initial_positions', value)
    if q0.size != model.n:
        raise ConfigError(f'parameter initial_positions={q0.tolist()!r}: expected {model.n} '
                          f'values (joints {list(model.joint_names)})')
    outside = (q0 < model.lower) | (q0 > model.upper)
    if np.any(outside):
        j = int(np.argmax(outside))
        raise ConfigError(f'parameter initial_positions={q0.tolist()!r}: joint '
                          f'{model.joint_names[j]!r} = {q0[j]:.6g} is outside its limits '
                          f'[{model.lower[j]:.6g}, {model.upper[j]:.6g}]')
    return q0


def command_order(model, names):
    """Return the chain indices of the command_joints names ([] = the chain's order)."""
    if not names:
        return tuple(range(model.n))
    unknown = [name for name in names if name not in model.joint_names]
    if unknown or len(set(names)) != len(names):
        what = (f'{unknown[0]!r} is not a joint of the chain' if unknown else
                'a joint is named twice')
        raise ConfigError(f'parameter command_joints={names!r}: {what} (chain joints: '
                          f'{list(model.joint_names)})')
    return tuple(model.joint_names.index(name) for name in names)


def cpu_set(name, value):
    """Return a list-of-CPUs parameter as a tuple (() for unset or []), or raise ConfigError."""
    if value is None or (isinstance(value, (list, tuple, bytes)) and len(value) == 0):
        return ()
    if not isinstance(value, (list, tuple)) or not all(
            isinstance(v, int) and not isinstance(v, bool) for v in value):
        raise ConfigError(f'parameter {name}={value!r}: expected a list of CPU numbers '
                          '(integers)')
    available = sorted(os.sched_getaffinity(0))
    missing = [v for v in value if v not in available]
    if missing:
        raise ConfigError(f'parameter {name}={list(value)!r}: CPU {missing[0]} is not available '
                          f'to this process (available: {available})')
    return tuple(value)


_NO_VALUE = object()
