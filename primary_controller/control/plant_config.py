# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
The plant's parameters and its restart rule: the validated `PlantConfig`, when the plant restarts.

One `ParamSpec` per parameter (control/parameters.py), defaults in config/plant.yaml (a test
holds the two one to one); every bad value is one line naming the parameter and the value
(`ConfigError`). `RestartRule` decides, for each stamped sample of a JointState torque stream,
whether the simulation advances to it, restarts at it (first sample, a gap longer than
max_gap_s, a plan's first sample with sync_on_plan) or ignores it (a stamp not after the last
one). No rclpy: `ros/plant_node.py` declares the parameters and applies the decisions.
"""
from dataclasses import dataclass, field

import numpy as np

from ..core.errors import ModelError
from ..sim.plant import INTEGRATORS
from ..sim.simulate import HOLDS
from .parameters import (config_defaults, ConfigError, finite_number, number_list, ParamSpec,
                         string_list)
from .robot_description import read_description

NODE_NAME = 'plant'
DEFAULTS_FILE = 'plant.yaml'
JOINT_STATE = 'sensor_msgs/msg/JointState'
FLOAT_ARRAY = 'std_msgs/msg/Float64MultiArray'
EFFORT_TYPES = ('auto', JOINT_STATE, FLOAT_ARRAY)

# Every parameter, in one place; config/plant.yaml holds the defaults, one to one.
PARAMETERS = (
    ParamSpec('robot_description',
              'URDF text of the plant; when non-empty it wins over robot_description_file and '
              "the topic. '' (with robot_description_file '') = the URDF the controller "
              'publishes on its ~/robot_description topic (transient local). Give another URDF '
              "here to simulate a robot that differs from the controller's model"),
    ParamSpec('robot_description_file',
              'path of a URDF file, or package://PKG/PATH (a .xacro file is expanded by xacro); '
              "'' = robot_description, else the controller's ~/robot_description topic"),
    ParamSpec('xacro_arguments',
              'arguments NAME:=VALUE of a .xacro robot_description_file; [] for none',
              array='string'),
    ParamSpec('base_link',
              "first link of the chain; '' = the controller's (~/model_parameters base_link). "
              'With a URDF parameter and both links given, MuJoCo compiles it at start-up'),
    ParamSpec('tip_link', "link whose pose is the simulated tip pose; '' = the controller's"),
    ParamSpec('controller',
              'the controller node, whose ~/model_parameters (transient local: chain, motor '
              'inertias -> armature, gravity, rate_hz, locked joints), ~/planned_path and '
              "~/robot_description the plant reads; relative: in the plant's namespace "
              '(/left/plant reads /left/primary_controller)'),
    ParamSpec('effort_topic',
              'the torque stream: a sensor_msgs/JointState whose effort carries Q (the '
              "controller's ~/joint_states), or a std_msgs/Float64MultiArray of Q in "
              "command_joints order; relative: in the plant's namespace"),
    ParamSpec('effort_topic_type',
              "message type of effort_topic; auto = the type the topic's publishers offer. "
              'Float64MultiArray carries no stamp: sample k is at t_0 + k / rate_hz, t_0 the '
              'ROS time of the first one', choices=EFFORT_TYPES),
    ParamSpec('command_joints',
              "joint order of a Float64MultiArray effort stream; [] = the controller's joint "
              "names (~/model_parameters joint_names), else the chain's", array='string'),
    ParamSpec('kp',
              'joint PD around the feedforward, one gain per chain joint: Q + kp (q_plan - q) '
              '+ kd (dq_plan - dq), N m/rad (N/m for prismatic joints), the planned q, dq from '
              "the same JointState sample; [] = zeros (the paper's pure primary controller)",
              array='double'),
    ParamSpec('kd',
              'derivative gains of the joint PD, as kp, N m s/rad (N s/m for prismatic '
              'joints); [] = zeros', array='double'),
    ParamSpec('hold',
              'effort between two samples: linear (interpolated; follows the smooth Q(t) of a '
              'plan to O(h^2)) or zero (each sample held until the next, as a DAC)',
              choices=HOLDS),
    ParamSpec('substeps',
              'integration steps per sample period at most (step <= 1 / (substeps rate_hz); '
              '10 at 1 kHz: 0.1 ms)', low=1, high=1000),
    ParamSpec('integrator',
              'MuJoCo integrator: RK4 (4th order; no stiff element here: no contact, no '
              'limit), implicit, implicitfast or Euler', choices=tuple(INTEGRATORS)),
    ParamSpec('initial_positions',
              'state at the first sample, rad or m, one per chain joint; [] = the first '
              "JointState's position and velocity (zeros within the limits for a "
              'Float64MultiArray stream)', array='double'),
    ParamSpec('sync_on_plan',
              'when a plan starts (its first sample, stamped as the first pose of '
              "~/planned_path), set the plant state to that sample's q, dq, so every motion "
              'starts from its planned state even after an idle drift (open loop under gravity '
              'is unstable). JointState streams only'),
    ParamSpec('max_gap_s',
              'a gap between two samples longer than this (s) restarts the plant at the new '
              "sample's state instead of integrating across it", low=0.0, high=86400.0),
    ParamSpec('queue_depth',
              'history depth of the effort subscription and the outputs (messages; 10000 = '
              '10 s at 1 kHz)', low=1, high=1000000),
)
PREFIXED_PARAMETERS = {
    'locked_joint_positions':
        "position (rad or m) of a joint off the chain; default: the controller's "
        'locked_joint_positions (its ~/model_parameters), which these override',
}


def default_parameters():
    """Return the default parameter values: the ros__parameters of config/plant.yaml."""
    return config_defaults(DEFAULTS_FILE, NODE_NAME)


@dataclass(frozen=True)
class PlantConfig:
    """Validated parameter values (gains and positions as float arrays, max_gap_s in ns)."""

    robot_description: str
    robot_description_file: str
    xacro_arguments: tuple
    base_link: str
    tip_link: str
    controller: str
    effort_topic: str
    effort_topic_type: str
    command_joints: tuple
    kp: np.ndarray
    kd: np.ndarray
    hold: str
    substeps: int
    integrator: str
    initial_positions: np.ndarray
    sync_on_plan: bool
    max_gap_ns: int
    queue_depth: int
    locked_joint_positions: dict = field(default_factory=dict)

    def restart_rule(self):
        """Return the `RestartRule` of these parameters."""
        return RestartRule(self.max_gap_ns, self.sync_on_plan,
                           bool(self.initial_positions.size))


def plant_config(values, locked=None):
    """
    Return the `PlantConfig` of the declared values {name: value}, or raise ConfigError.

    locked: the locked_joint_positions.NAME parameters, {NAME: value}.
    """
    kp = number_list('kp', values['kp'] or [])
    kd = number_list('kd', values['kd'] or [])
    q_init = number_list('initial_positions', values['initial_positions'] or [])
    command_joints = string_list('command_joints', values['command_joints'])
    max_gap_ns = int(finite_number('max_gap_s', values['max_gap_s']) * 1e9)
    if not values['controller'].strip('/'):
        raise ConfigError("parameter controller='': expected the controller node's name")
    if not values['effort_topic']:
        raise ConfigError("parameter effort_topic='': expected a topic name")
    xacro_arguments = string_list('xacro_arguments', values['xacro_arguments'])
    return PlantConfig(
        values['robot_description'], values['robot_description_file'], tuple(xacro_arguments),
        values['base_link'], values['tip_link'], values['controller'], values['effort_topic'],
        values['effort_topic_type'], tuple(command_joints), kp, kd, values['hold'],
        int(values['substeps']), values['integrator'], q_init, bool(values['sync_on_plan']),
        max_gap_ns, int(values['queue_depth']), dict(locked or {}))


def description_parameter(config):
    """Return the URDF text given by parameters, or None (then: the topic); ConfigError."""
    try:
        if config.robot_description:
            return config.robot_description
        if config.robot_description_file:
            return read_description(config.robot_description_file, config.xacro_arguments)
    except ModelError as exc:
        raise ConfigError(f'parameter {exc}') from None
    return None


def check_joint_counts(config, joint_names):
    """Raise ConfigError unless kp, kd and initial_positions have one value per joint or none."""
    n = len(joint_names)
    for name, value in (('kp', config.kp), ('kd', config.kd),
                        ('initial_positions', config.initial_positions)):
        if value.size not in (0, n):
            raise ConfigError(f'parameter {name}={value.tolist()}: expected {n} values '
                              f'(joints {list(joint_names)}) or []')


def command_columns(config, controller_joints, joint_names):
    """
    Return (per chain joint its index in a Float64MultiArray sample, the sample's length).

    The order: command_joints, else the controller's (controller_joints); ConfigError when a
    chain joint is missing from it.
    """
    order = list(config.command_joints) or list(controller_joints)
    missing = [j for j in joint_names if j not in order]
    if missing:
        raise ConfigError(f'parameter command_joints={order!r}: joints {missing} of the '
                          'chain are missing')
    return np.array([order.index(j) for j in joint_names]), len(order)


def float_array_stamp(t0_ns, k, rate_hz):
    """Return the stamp (int ns) of sample k of a Float64MultiArray stream: t_0 + k / rate_hz."""
    return t0_ns + int(round(k * 1e9 / rate_hz))


FIRST_SAMPLE = 'first sample'
PLAN_START = 'plan start'
ADVANCE, RESTART, DROP, NO_POSITION = 'advance', 'restart', 'drop', 'no position'


@dataclass(frozen=True)
class Step:
    """
    What the plant does with one stamped sample: ADVANCE to it, RESTART at it, or ignore it.

    Ignored: DROP (its stamp is not after the last one) or NO_POSITION (it should restart the
    plant at its q, which it does not carry). why: the restart's reason (FIRST_SAMPLE,
    'gap of N s', PLAN_START) or what was ignored;
    from_initial: a restart from initial_positions (at rest), not from the sample's q, dq.
    """

    action: str
    why: str = ''
    from_initial: bool = False

    def log_line(self, t_ns):
        """Return the INFO line of a restart at t_ns other than the first sample, else ''."""
        if self.action != RESTART or self.why == FIRST_SAMPLE:
            return ''
        return f"{self.why} at {t_ns} ns: plant state set to the sample's q, dq"


@dataclass(frozen=True)
class RestartRule:
    """
    When a JointState stream restarts the plant (max_gap_ns int ns, sync_on_plan, has_initial).

    has_initial: initial_positions given (the first sample starts from them).
    """

    max_gap_ns: int
    sync_on_plan: bool = True
    has_initial: bool = False

    def step(self, last_ns, t_ns, plan_start=False, has_position=True):
        """
        Return the `Step` for a sample stamped t_ns (int ns) after the last one, last_ns.

        last_ns: None before the first sample (or after a divergence); plan_start: t_ns is the
        first stamp of a plan; has_position: the sample carries q for every joint. In order:
        the first sample restarts; a stamp not after the last is dropped; a gap longer than
        max_gap_ns restarts; a plan's first sample restarts with sync_on_plan and a position.
        A restart from the sample without its q is NO_POSITION.
        """
        if last_ns is None:
            why = FIRST_SAMPLE
        elif t_ns <= last_ns:
            return Step(DROP, f'a sample stamped {t_ns} ns, not after the last one '
                              f'({last_ns} ns)')
        elif t_ns - last_ns > self.max_gap_ns:
            why = f'gap of {(t_ns - last_ns) * 1e-9:.3f} s'
        elif self.sync_on_plan and plan_start and has_position:
            why = PLAN_START
        else:
            return Step(ADVANCE)
        from_initial = self.has_initial and why == FIRST_SAMPLE
        if not from_initial and not has_position:
            return Step(NO_POSITION,
                        'a first JointState without position (set initial_positions)')
        return Step(RESTART, why, from_initial)
