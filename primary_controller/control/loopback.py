# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
DDS on loopback only: the stream process's middleware settings, and the proof of its sockets.

The default since the stress benchmark (scripts/bench_stress.py) measured both side by side (README
"Middleware"); PRIMARY_CONTROLLER_STREAM_TRANSPORT=shm in the controller's environment takes
rmw_fastrtps' own LOCALHOST set-up instead, any other value is refused in one line
(`transport_refusal`). With udp_loopback, the stream process does not take rmw_fastrtps' LOCALHOST
set-up (which always adds Fast DDS's shared-memory transport, whose port open can hold the stream
writer ~333 ms when a reader joins: config/fastdds_stream_loopback.xml says why). It starts with
discovery range SYSTEM_DEFAULT and a Fast DDS profile whose only transport is UDPv4 on 127.0.0.1
(`stream_environment`), and then proves what it bound: every socket of the process on a loopback
address (`non_loopback`, read from /proc), else it refuses to stream. The project's rule (DDS never
leaves the machine) holds whatever the caller's environment says: the profile is the package's (or
one given by PRIMARY_CONTROLLER_STREAM_FASTDDS_PROFILE), the variables that could widen it are
removed, and the profile is read before the process starts (`profile_refusal`): Fast DDS falls back
to its defaults (every interface, multicast) on a profile it cannot read, so the proof after
binding alone would come after the first announcements.

Under another middleware (RMW_IMPLEMENTATION other than rmw_fastrtps_cpp) or when the caller did
not ask for LOCALHOST, the environment is left as it is (the caller chose its range). Reading
/proc by hand: no library lists a process's bound sockets (psutil would, but is not a dependency).
"""
import ipaddress
import os
from pathlib import Path
import xml.etree.ElementTree as ElementTree

from ..paths import config_file

PROFILE = 'fastdds_stream_loopback.xml'
PROFILE_VARIABLE = 'PRIMARY_CONTROLLER_STREAM_FASTDDS_PROFILE'   # another profile (checked too)
PROVE_VARIABLE = 'PRIMARY_CONTROLLER_STREAM_LOOPBACK'   # set for the stream process: prove it
TRANSPORT_VARIABLE = 'PRIMARY_CONTROLLER_STREAM_TRANSPORT'   # udp_loopback (default) or shm
TRANSPORTS = ('udp_loopback', 'shm')
FASTDDS = ('', 'rmw_fastrtps_cpp')
# Variables that would change what the stream's participant binds or whom it contacts.
WIDENING = ('ROS_LOCALHOST_ONLY', 'ROS_STATIC_PEERS', 'FASTDDS_DEFAULT_PROFILES_FILE',
            'FASTDDS_BUILTIN_TRANSPORTS', 'RMW_FASTRTPS_USE_QOS_FROM_XML',
            'ROS_DISCOVERY_SERVER', 'FASTDDS_ENVIRONMENT_FILE')
SOCKET_TABLES = ('udp', 'udp6', 'tcp', 'tcp6')


def transport(env):
    """Return the stream transport environment env asks for (udp_loopback when unset or empty)."""
    return env.get(TRANSPORT_VARIABLE) or TRANSPORTS[0]


def transport_refusal(env):
    """Return one line naming an unknown PRIMARY_CONTROLLER_STREAM_TRANSPORT of env, else ''."""
    if transport(env) in TRANSPORTS:
        return ''
    return (f'{TRANSPORT_VARIABLE}={env[TRANSPORT_VARIABLE]!r}: expected one of '
            f'{", ".join(TRANSPORTS)} (unset: {TRANSPORTS[0]})')


def uses_loopback_profile(env):
    """Return whether the stream process of a caller with environment env takes the profile."""
    return (transport(env) == 'udp_loopback'
            and env.get('RMW_IMPLEMENTATION', '') in FASTDDS
            and env.get('ROS_AUTOMATIC_DISCOVERY_RANGE', '') == 'LOCALHOST')


def stream_environment(env):
    """Return the environment of the stream process started by a caller with env (a dict)."""
    if not uses_loopback_profile(env):
        return dict(env)
    out = {k: v for k, v in env.items() if k not in WIDENING}
    out['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'SYSTEM_DEFAULT'
    out['FASTRTPS_DEFAULT_PROFILES_FILE'] = str(env.get(PROFILE_VARIABLE) or config_file(PROFILE))
    out[PROVE_VARIABLE] = '1'
    return out


def checked_stream_environment(env):
    """
    Return (the stream's environment for a caller's env, '' or the line refusing it).

    Refused before DDS starts: an unknown transport, or a profile that could reach beyond
    loopback (`profile_refusal`); the sockets are proven after binding (`loopback_refusal`).
    """
    out = stream_environment(env)
    refusal = transport_refusal(env) or (
        profile_refusal(out['FASTRTPS_DEFAULT_PROFILES_FILE']) if out.get(PROVE_VARIABLE)
        else '')
    return out, refusal


def _loopback_text(text):
    try:
        return ipaddress.ip_address((text or '').strip()).is_loopback
    except ValueError:
        return False


def _tag(element):
    return element.tag.rsplit('}', 1)[-1]


def _find(element, path):
    """Return the children along path ('a/b') of element, namespace-blind."""
    found = [element]
    for name in path.split('/'):
        found = [child for parent in found for child in parent if _tag(child) == name]
    return found


def profile_refusal(path):
    """
    Return one line saying why a Fast DDS profile may reach beyond loopback ('' when it cannot).

    It must have one default participant profile without the built-in transports, whose user
    transports are UDPv4 with an interface whitelist of loopback addresses only, every address
    it names a loopback one, and no multicast locator.
    """
    where = f'Fast DDS profile {path}'
    try:
        root = ElementTree.parse(path).getroot()
    except (OSError, ElementTree.ParseError) as exc:
        return f'{where}: cannot be read ({exc})'
    participants = [p for p in root.iter() if _tag(p) == 'participant'
                    and p.get('is_default_profile') == 'true']
    if len(participants) != 1:
        return f'{where}: expected one participant profile with is_default_profile="true"'
    rtps = participants[0]
    builtin = _find(rtps, 'rtps/useBuiltinTransports')
    if [b.text.strip().lower() for b in builtin] != ['false']:
        return f'{where}: the participant must set <useBuiltinTransports>false'
    descriptors = {(d.findtext('{*}transport_id') or '').strip(): d
                   for d in root.iter() if _tag(d) == 'transport_descriptor'}
    used = [t.text.strip() for t in _find(rtps, 'rtps/userTransports/transport_id')]
    if not used:
        return f'{where}: the participant names no user transport'
    for name in used:
        descriptor = descriptors.get(name)
        kind = '' if descriptor is None else (descriptor.findtext('{*}type') or '').strip()
        listed = [] if descriptor is None else [
            a.text for a in descriptor.iter() if _tag(a) == 'address']
        if kind != 'UDPv4' or not listed or not all(map(_loopback_text, listed)):
            return (f'{where}: transport {name!r} must be UDPv4 with an interfaceWhiteList of '
                    'loopback addresses only')
    for element in rtps.iter():
        if 'Multicast' in _tag(element) and len(element):
            return f'{where}: the participant has a multicast locator ({_tag(element)})'
        if _tag(element) == 'address' and not _loopback_text(element.text):
            return f'{where}: the participant names address {element.text!r}, not loopback'
    return ''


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
