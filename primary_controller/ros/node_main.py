# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
The part of a node's main() that every node shares: start, spin, one-line errors, clean stop.

`controller_node` and `plant_node` run through `spin_node`; the recorder's main() differs (a
second signal ends it at once) and keeps its own, with the same command-line checks
(`init_ros`, `unknown_arguments`, `warn_unmatched_params_files`).

A node that must still talk when it stops (the controller announces the stop of a running
motion on ~/stops) spins with `stop_with_context_up`: once it is made, SIGINT and SIGTERM are
taken from rclpy (whose handler shuts the context down first, ros2/rclpy#1352) and end the spin
within SIGNAL_POLL_S, so `node.stop()` runs with its publishers alive; during its construction
rclpy's handler stays (a Ctrl-C at start-up ends it as before).
"""
import difflib
import os
import re
import signal
import sys

import rclpy
from rclpy.exceptions import (InvalidParameterTypeException, InvalidParameterValueException,
                              ParameterException)

from rclpy.executors import ExternalShutdownException
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.logging import get_logger_level, LoggingSeverity, set_logger_level
from ..control.parameters import section_matches, unmatched_params_files

PARAMETER_ERRORS = (ParameterException, InvalidParameterTypeException,
                    InvalidParameterValueException)
SIGNAL_POLL_S = 0.05     # stop_with_context_up: a signal ends the spin within this long


def spin_until_signal(executor, context):
    """
    Spin until SIGINT or SIGTERM (taken from rclpy here) or the context's shutdown.

    Then Python's own handlers are back: a second Ctrl-C during the node's stop raises
    KeyboardInterrupt (the wait for rest ends at once; the entry point exits 0 quietly), a
    second SIGTERM ends the process.
    """
    asked = []
    previous = {signum: signal.signal(signum, lambda number, frame: asked.append(number))
                for signum in (signal.SIGINT, signal.SIGTERM)}
    try:
        while context.ok() and not asked:
            executor.spin_once(timeout_sec=SIGNAL_POLL_S)
    finally:
        for signum, handler in previous.items():
            signal.signal(signum, signal.default_int_handler if signum == signal.SIGINT
                          else handler if handler is not None else signal.SIG_DFL)
    return asked


def clean_rcl_error(text):
    """Return rcl's error text without its source locations and empty parts."""
    text = re.sub(r',? at \S+\.(?:c|cpp):\d+', '', str(text))
    for empty in ('. Error: error not set', 'failed to initialize rcl: ',
                  'Failed to parse ROS arguments: '):
        text = text.replace(empty, '')
    return text.strip()


def command_line_problem(args, error):
    """
    Return one line naming what is wrong with the command line rcl refused.

    args: the arguments given (sys.argv by default); error: the RCLError (rcl's own text names
    the rule and its value: "Couldn't parse params file: '--params-file broken.yaml'").
    """
    args = list(sys.argv if args is None else args)
    for flag, value in zip(args, args[1:] + ['']):
        if flag == '--params-file' and value and not os.path.isfile(value):
            return f'bad command line: --params-file {value}: no such file'
        if flag in ('-p', '--param') and value.endswith(':=') and ':=' not in value[:-2]:
            return f'bad command line: {flag} {value} gives parameter {value[:-2]} no value'
    text = clean_rcl_error(error)
    if 'parse' not in text.lower():     # not the arguments: e.g. a bad ROS_DOMAIN_ID
        return f'cannot start ROS: {text}'
    remap = re.match(r"Couldn't parse remap rule: '(.*)'\. Error: (.*)", text)
    if remap:    # rcl's own words are its lexer's ("Expected lexeme type 19, got 18 at ...")
        return (f'bad command line: {remap.group(1)}: not a remap rule (FROM:=TO, names of '
                f"letters, digits, '_' and '/'; rcl: {remap.group(2)})")
    return f'bad command line: {text}'


def try_shutdown(context=None):
    """
    Shut the context down (rclpy's try_shutdown), quiet when a signal did it at the same moment.

    Jazzy's rclpy (7.1) shuts every context down from its signal thread on SIGINT/SIGTERM; a
    try_shutdown that finds the context still valid a moment before raises "rcl_shutdown already
    called" (ros2/rclpy#1352, fixed on rolling by #1353): that is the shutdown asked, not an
    error. Re-raised while the context is still up (any other failure to shut down).
    """
    try:
        rclpy.try_shutdown(context=context)
    except _rclpy.RCLError:
        if rclpy.ok(context=context):
            raise


def init_ros(args, signal_handler_options=None):
    """
    rclpy.init(args); return None, or the one line saying why rcl refused it.

    rcl logs its own "Failed to parse global arguments" line before raising: silenced, so that
    the line returned is the only one. signal_handler_options: as rclpy.init's.
    """
    level = get_logger_level('rcl')
    set_logger_level('rcl', LoggingSeverity.FATAL)
    try:
        rclpy.init(args=args, signal_handler_options=signal_handler_options)
    except _rclpy.RCLError as err:
        return command_line_problem(args, err)
    finally:
        if get_logger_level('rcl') == LoggingSeverity.FATAL:
            set_logger_level('rcl', level)
    return None


def non_ros_arguments(args):
    """
    Return (args without the ROS arguments, None), or (None, the line naming what rcl refuses).

    args: the command line, program name first (rclpy's remove_ros_args, whose refusal of a
    malformed --ros-args part is an RCLError traceback otherwise).
    """
    from rclpy.utilities import remove_ros_args
    try:
        return remove_ros_args(list(args)), None
    except _rclpy.RCLError as err:
        return None, command_line_problem(args, err)


def unknown_arguments(program, args=None):
    """
    Return the line refusing arguments outside --ros-args (the nodes take none), or None.

    args: the command line (sys.argv by default), program name first. Also the line naming a
    --ros-args part rcl refuses (when called before rclpy.init, which says it first).
    """
    rest, problem = non_ros_arguments(sys.argv if args is None else args)
    extra = [] if problem else rest[1:]
    if not extra:
        return problem
    return (f'bad command line: unknown argument{"s" if len(extra) > 1 else ""} '
            f'{" ".join(extra)} ({program} takes only ROS arguments: --ros-args -p NAME:=VALUE '
            '--params-file FILE -r FROM:=TO ...)')


def unmatched_parameter_rules(args, node_fqn):
    """
    Return a WARN line for each `-p NODE:NAME:=VALUE` of args whose NODE is not this node.

    rcl gives such a rule to the node NODE of the root namespace only, and drops it without a
    word for every other: a misspelt node name, or a node in a namespace, runs on the default.
    """
    lines = []
    for flag, rule in zip(args, args[1:]):
        target, _, value = rule.partition(':=')
        if flag not in ('-p', '--param') or ':' not in target:
            continue
        node, _, name = target.rpartition(':')
        if section_matches(node, node_fqn):
            continue
        mine = node_fqn.rpartition('/')[2]
        fix = f'write {flag} {name}:={value}'
        if section_matches(mine, node_fqn) and difflib.get_close_matches(node, [mine], 1, 0.6):
            fix = f'did you mean {flag} {mine}:{name}:={value}?'
        lines.append(f'{flag} {rule}: gives {name} to the node /{node.lstrip("/")}, not to this '
                     f'node ({node_fqn}): ignored ({fix})')
    return lines


def warn_unmatched_params_files(node, args=None):
    """
    Log one WARN per --params-file or `-p NODE:NAME:=VALUE` of the command line not for node.

    args: the command line (sys.argv by default); what applies to node is checked by
    `unknown_parameters` when it is declared.
    """
    args = list(sys.argv if args is None else args)
    fqn = node.get_fully_qualified_name()
    for line in unmatched_params_files(args, fqn) + unmatched_parameter_rules(args, fqn):
        node.get_logger().warning(line)


def spin_node(node_name, make_node, make_executor, args=None, errors=(),
              stop_with_context_up=False):
    """
    Start rclpy, make the node and spin it until Ctrl-C or shutdown; return (code, node).

    code: 2 for arguments outside --ros-args, a command line rcl refuses or a parameter rclpy
    refuses, else the code of the first (exception class, code, prefix) of errors the node's
    construction or spin raised, each said in one line `[node_name] prefix exception` on
    stderr; None when the node just stopped (the caller decides). node: None when it was never
    made. The node is stopped (`node.stop()`) and destroyed in every case; no traceback unless
    the context is still up. stop_with_context_up: SIGINT and SIGTERM end the spin with the
    context up (`spin_until_signal`; a second one during the stop ends it at once).
    """
    # rclpy.init first: it refuses a malformed --ros-args part (a params file YAML cannot read,
    # a trailing --params-file, -p NAME:=[0.1) in one line; remove_ros_args, which
    # unknown_arguments calls, would raise the same as a traceback.
    problem = init_ros(args) or unknown_arguments(node_name, args)
    if problem:
        print(f'[{node_name}] {problem}', file=sys.stderr)
        try_shutdown()
        return 2, None
    node = None
    try:
        node = make_node()
        warn_unmatched_params_files(node, args)
        executor = make_executor()
        executor.add_node(node)
        if stop_with_context_up:
            spin_until_signal(executor, node.context)
        else:
            executor.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except Exception as exc:   # e.g. RCLError: Ctrl-C shut the context down under the wait
        for cls, code, prefix in errors + ((PARAMETER_ERRORS, 2, 'bad parameter: '),):
            if isinstance(exc, cls):
                print(f'[{node_name}] {prefix}{exc}', file=sys.stderr)
                return code, node
        if rclpy.ok():
            raise
    finally:
        if node is not None:
            node.stop()
            node.destroy_node()
        try_shutdown()
    return None, node
