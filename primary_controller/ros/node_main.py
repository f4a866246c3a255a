"""
The part of a node's main() that every node shares: start, spin, one-line errors, clean stop.

`controller_node` and `plant_node` run through `spin_node`; the recorder's main() differs (a
second signal ends it at once) and keeps its own.
"""
import sys

import rclpy
from rclpy.exceptions import (InvalidParameterTypeException, InvalidParameterValueException,
                              ParameterException)

from rclpy.executors import ExternalShutdownException
from ..control.parameters import unmatched_params_files

PARAMETER_ERRORS = (ParameterException, InvalidParameterTypeException,
                    InvalidParameterValueException)


def unknown_arguments(program, args=None):
    """
    Return the line refusing arguments outside --ros-args (the nodes take none), or None.

    args: the command line (sys.argv by default), program name first.
    """
    from rclpy.utilities import remove_ros_args
    extra = remove_ros_args(list(sys.argv if args is None else args))[1:]
    if not extra:
        return None
    return (f'bad command line: unknown argument{"s" if len(extra) > 1 else ""} '
            f'{" ".join(extra)} ({program} takes only ROS arguments: --ros-args -p NAME:=VALUE '
            '--params-file FILE -r FROM:=TO ...)')


def warn_unmatched_params_files(node, args=None):
    """Log one WARN per --params-file of the command line that applies to no section of node."""
    for line in unmatched_params_files(list(sys.argv if args is None else args),
                                       node.get_fully_qualified_name()):
        node.get_logger().warning(line)


def spin_node(node_name, make_node, make_executor, args=None, errors=()):
    """
    Start rclpy, make the node and spin it until Ctrl-C or shutdown; return (code, node).

    code: 2 for arguments outside --ros-args, a command line rcl refuses or a parameter rclpy
    refuses, else the code of the first (exception class, code, prefix) of errors the node's
    construction or spin raised, each said in one line `[node_name] prefix exception` on
    stderr; None when the node just stopped (the caller decides). node: None when it was never
    made. The node is stopped (`node.stop()`) and destroyed in every case; no traceback unless
    the context is still up.
    """
    problem = unknown_arguments(node_name, args)
    if problem:
        print(f'[{node_name}] {problem}', file=sys.stderr)
        return 2, None
    try:
        rclpy.init(args=args)
    except Exception as exc:  # malformed --ros-args or params file: say so, no traceback
        print(f'[{node_name}] cannot start: {exc}', file=sys.stderr)
        return 2, None
    node = None
    try:
        node = make_node()
        warn_unmatched_params_files(node, args)
        executor = make_executor()
        executor.add_node(node)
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
        rclpy.try_shutdown()
    return None, node
