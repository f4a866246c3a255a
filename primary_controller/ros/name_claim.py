# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
One node per name: a second controller_node with the same name in the same ROS domain is refused.

ROS 2 lets two nodes share a fully qualified name (ros2 node list shows it twice, with a
warning); two controllers of one name would serve the same services and stream on the same
topics. On one machine, a lock file per (domain, name), taken with flock, settles it at once
and is released by the kernel when the process ends, however it ends. Then the ROS graph is
asked (`check_graph`): a node of the name discovered in the domain (another machine, or a
process with another temporary directory) refuses the start too. Discovery takes time (0.3 to
2.2 s measured on a loaded 2-core machine), so the controller looks for up to
name_check_wait_s from its creation, before its stream starts; a duplicate discovered later
is not seen. A controller that died without leaving the graph (SIGKILL) stays in it until its
DDS lease ends; the refusal then says so.
"""
import fcntl
import os
import re
import tempfile
import time
from pathlib import Path

GRAPH_POLL_S = 0.02    # s between two looks at the graph
ADVICE = ('stop it, or start this one with another name (-r __node:=NAME) or namespace '
          '(-r __ns:=/NS)')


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

    The file holds the pid of the holder and its lifecycle state (`note_state`), for the
    message.
    """
    path = lock_path(fqn, domain_id)
    handle = open(path, 'a+', encoding='utf-8')
    handle.seek(0)
    try:
        fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        holder = (handle.read().split() or ['?'])
        handle.close()
        state = f', lifecycle state {holder[1]}' if len(holder) > 1 else ''
        raise NameTaken(f'a node named {fqn} already runs in ROS_DOMAIN_ID {_domain(domain_id)} '
                        f'(pid {holder[0]}{state}): {ADVICE}') from None
    previous = (handle.read().split() or [''])[0]
    handle.previous_holder = int(previous) if previous.isdigit() else None
    handle.seek(0)
    handle.truncate()
    handle.write(str(os.getpid()))
    handle.flush()
    return handle


def note_state(lock, state):
    """Write the holder's lifecycle state beside its pid in its lock file (for a refusal)."""
    lock.seek(0)
    lock.truncate()
    lock.write(f'{os.getpid()} {state}')
    lock.flush()


def claim_node(node, until, domain_id=None):
    """
    Take node's name: this host's lock (`claim`), then the graph until `until` (`check_graph`).

    Return the open lock file (keep it open), or raise NameTaken (the lock released).
    """
    lock = claim(node.get_fully_qualified_name(), domain_id)
    try:
        check_graph(node, until, lock.previous_holder, domain_id)
    except NameTaken:
        lock.close()
        raise
    return lock


def _domain(domain_id):
    return os.environ.get('ROS_DOMAIN_ID', '0') if domain_id is None else domain_id


def _alive(pid):
    """Return True when a process pid runs (or cannot be signalled: another user's)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def check_graph(node, until, previous_holder=None, domain_id=None, monotonic=time.monotonic,
                sleep=time.sleep):
    """
    Raise NameTaken when the ROS graph shows another node of node's name before until.

    until: a monotonic time, s (the wait for discovery ends then; one look at least).
    previous_holder: the pid that held this host's lock before (`claim`), for the message.
    """
    fqn = node.get_fully_qualified_name()
    context = getattr(node, 'context', None)
    while not others_in_graph(node):
        if monotonic() >= until or (context is not None and not context.ok()):
            return     # waited enough, or Ctrl-C: the node's start ends at its next step
        sleep(GRAPH_POLL_S)
    why = 'found in the ROS graph: on another machine, or a process with another TMPDIR'
    if previous_holder is not None and not _alive(previous_holder):
        why = (f'found in the ROS graph; pid {previous_holder}, the last one of this name here, '
               'has ended: if it died (SIGKILL, a crash), DDS forgets it when its lease ends '
               '(about 20 s): try again then')
    raise NameTaken(f'a node named {fqn} already runs in ROS_DOMAIN_ID {_domain(domain_id)} '
                    f'({why}): {ADVICE}')


def others_in_graph(node):
    """Return how many other nodes of the graph have this node's fully qualified name."""
    me = node.get_fully_qualified_name()
    names = node.get_node_names_and_namespaces()
    same = sum(1 for name, ns in names if (ns.rstrip('/') + '/' + name) == me)
    return max(0, same - 1)
