"""
One node per name: a second controller_node with the same name in the same ROS domain is refused.

ROS 2 lets two nodes share a fully qualified name (ros2 node list shows it twice, with a
warning); two controllers of one name would serve the same services and stream on the same
topics. On one machine, a lock file per (domain, name), taken with flock, settles it at once
and is released by the kernel when the process ends, however it ends. Across machines the
controller also looks at the ROS graph once it is up (`others_in_graph`).
"""
import fcntl
import os
import re
import tempfile
from pathlib import Path


class NameTaken(RuntimeError):
    """Another node of the same name runs; str() says which, in one line."""


def lock_path(fqn, domain_id=None):
    """Return the lock file of a node name (fully qualified) in a ROS domain."""
    domain = os.environ.get('ROS_DOMAIN_ID', '0') if domain_id is None else domain_id
    safe = re.sub(r'[^A-Za-z0-9_]', '_', fqn.strip('/')) or 'root'
    return Path(tempfile.gettempdir()) / f'primary_controller.domain{domain}.{safe}.lock'


def claim(fqn, domain_id=None):
    """
    Take the name for this process; return the open lock file (keep it open), or NameTaken.

    The file holds the pid of the holder, for the message.
    """
    path = lock_path(fqn, domain_id)
    handle = open(path, 'a+', encoding='utf-8')
    try:
        fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        handle.seek(0)
        holder = handle.read().strip() or '?'
        handle.close()
        domain = os.environ.get('ROS_DOMAIN_ID', '0') if domain_id is None else domain_id
        raise NameTaken(f'a node named {fqn} already runs in ROS_DOMAIN_ID {domain} (pid '
                        f'{holder}): stop it, or start this one with another name '
                        '(-r __node:=NAME) or namespace (-r __ns:=/NS)') from None
    handle.seek(0)
    handle.truncate()
    handle.write(str(os.getpid()))
    handle.flush()
    return handle


def others_in_graph(node):
    """Return how many other nodes of the graph have this node's fully qualified name."""
    me = node.get_fully_qualified_name()
    names = node.get_node_names_and_namespaces()
    same = sum(1 for name, ns in names if (ns.rstrip('/') + '/' + name) == me)
    return max(0, same - 1)
