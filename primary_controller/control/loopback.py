"""
DDS on loopback only: the stream process's middleware settings, and the proof of its sockets.

The stream process does not take rmw_fastrtps' LOCALHOST set-up (which always adds Fast DDS's
shared-memory transport, whose port open can hold the stream writer ~333 ms when a reader joins:
config/fastdds_stream_loopback.xml says why). It starts with discovery range SYSTEM_DEFAULT and
a Fast DDS profile whose only transport is UDPv4 on 127.0.0.1 (`stream_environment`), and then
proves what it bound: every socket of the process on a loopback address (`non_loopback`, read
from /proc), else it refuses to stream. The project's rule (DDS never leaves the machine) holds
whatever the caller's environment says: the profile is the package's, the variables that could
widen it are removed.

Under another middleware (RMW_IMPLEMENTATION other than rmw_fastrtps_cpp) or when the caller did
not ask for LOCALHOST, the environment is left as it is (the caller chose its range). Reading
/proc by hand: no library lists a process's bound sockets (psutil would, but is not a dependency).
"""
import ipaddress
import os
from pathlib import Path

from ..paths import config_file

PROFILE = 'fastdds_stream_loopback.xml'
PROFILE_VARIABLE = 'PRIMARY_CONTROLLER_STREAM_FASTDDS_PROFILE'   # another profile (checked too)
FASTDDS = ('', 'rmw_fastrtps_cpp')
# Variables that would change what the stream's participant binds or whom it contacts.
WIDENING = ('ROS_LOCALHOST_ONLY', 'ROS_STATIC_PEERS', 'FASTDDS_DEFAULT_PROFILES_FILE',
            'FASTDDS_BUILTIN_TRANSPORTS', 'RMW_FASTRTPS_USE_QOS_FROM_XML',
            'ROS_DISCOVERY_SERVER', 'FASTDDS_ENVIRONMENT_FILE')
SOCKET_TABLES = ('udp', 'udp6', 'tcp', 'tcp6')


def uses_loopback_profile(env):
    """Return whether the stream process of a caller with environment env takes the profile."""
    return (env.get('RMW_IMPLEMENTATION', '') in FASTDDS
            and env.get('ROS_AUTOMATIC_DISCOVERY_RANGE', '') == 'LOCALHOST')


def stream_environment(env):
    """Return the environment of the stream process started by a caller with env (a dict)."""
    if not uses_loopback_profile(env):
        return dict(env)
    out = {k: v for k, v in env.items() if k not in WIDENING}
    out['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'SYSTEM_DEFAULT'
    out['FASTRTPS_DEFAULT_PROFILES_FILE'] = str(env.get(PROFILE_VARIABLE) or config_file(PROFILE))
    return out


def _address(hex_address):
    """Return the IP address of /proc/net's 'HEX:PORT' form (little-endian 32-bit words)."""
    ip_hex = hex_address.split(':')[0]
    words = [bytes.fromhex(ip_hex[i:i + 8])[::-1] for i in range(0, len(ip_hex), 8)]
    return ipaddress.ip_address(b''.join(words))


def bound_sockets(pid='self', proc=Path('/proc')):
    """Return [(table, address, port)] of the IP sockets process pid holds open."""
    proc = Path(proc)
    inodes = set()
    for fd in (proc / str(pid) / 'fd').iterdir():
        try:
            target = os.readlink(fd)
        except OSError:          # closed meanwhile
            continue
        if target.startswith('socket:['):
            inodes.add(target[8:-1])
    out = []
    for table in SOCKET_TABLES:
        path = proc / str(pid) / 'net' / table
        if not path.exists():
            continue
        for line in path.read_text().splitlines()[1:]:
            fields = line.split()
            if len(fields) > 9 and fields[9] in inodes:
                local = fields[1]
                out.append((table, _address(local), int(local.split(':')[1], 16)))
    return out


def non_loopback(sockets):
    """Return the sockets of `bound_sockets` bound to an address other than loopback."""
    return [(table, address, port) for table, address, port in sockets
            if not address.is_loopback]


def loopback_refusal(pid='self', proc=Path('/proc')):
    """Return one line naming the sockets of pid not on loopback ('' when all are)."""
    wide = non_loopback(bound_sockets(pid, proc))
    if not wide:
        return ''
    listed = ', '.join(f'{table} {address}:{port}' for table, address, port in wide)
    return (f'refusing to stream: the stream process bound {listed}, not only loopback '
            f'(DDS must stay on this machine; check {PROFILE_VARIABLE} and the Fast DDS profile)')
