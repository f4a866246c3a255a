# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
The stream process's DDS stays on loopback: its environment, and the proof read from /proc.

`control.loopback` gives the stream process a Fast DDS profile of UDPv4 on 127.0.0.1 (no shared
memory) and lists what a process bound. Shown on real processes: a publisher started with the
stream's environment binds loopback only and a LOCALHOST-mode reader of another process hears it;
a participant without the profile (in a network namespace of its own, whose only interface is
loopback, so that nothing it sends can leave the machine) binds the wildcard address, and the
proof names it.
"""
import json
import os
import shutil
import subprocess
import sys
import textwrap

import pytest

from primary_controller.control import loopback

PUBLISHER = textwrap.dedent("""
    import json, os, sys, time
    import rclpy
    from std_msgs.msg import String
    from primary_controller.control.loopback import bound_sockets
    rclpy.init()
    node = rclpy.create_node('loopback_probe')
    pub = node.create_publisher(String, sys.argv[1], 10)
    end = time.monotonic() + float(sys.argv[2])
    while time.monotonic() < end:
        pub.publish(String(data='probe'))
        time.sleep(0.005)
    print(json.dumps([[t, str(a), p] for t, a, p in bound_sockets()]), flush=True)
    os._exit(0)
""")
READER = textwrap.dedent("""
    import sys, time
    import rclpy
    from std_msgs.msg import String
    rclpy.init()
    node = rclpy.create_node('loopback_reader')
    got = []
    node.create_subscription(String, sys.argv[1], got.append, 10)
    end = time.monotonic() + float(sys.argv[2])
    while time.monotonic() < end and not got:
        rclpy.spin_once(node, timeout_sec=0.05)
    print(len(got), flush=True)
""")


def _fake_proc(tmp_path, sockets):
    """Build /proc/<pid>/{fd,net} for sockets [(table, hex_local, inode, ours)]; return proc."""
    pid = tmp_path / '4242'
    (pid / 'fd').mkdir(parents=True)
    (pid / 'net').mkdir()
    tables = {}
    for k, (table, local, inode, ours) in enumerate(sockets):
        if ours:
            os.symlink(f'socket:[{inode}]', pid / 'fd' / str(10 + k))
        tables.setdefault(table, []).append(
            f'{k}: {local} 00000000:0000 07 00000000:00000000 00:00000000 00000000 0 0 {inode} 2')
    os.symlink('/dev/null', pid / 'fd' / '0')
    for table, rows in tables.items():
        (pid / 'net' / table).write_text('  sl  local_address rem_address ...\n'
                                         + '\n'.join(rows) + '\n')
    return tmp_path


def test_addresses_are_read_as_proc_net_writes_them(tmp_path):
    """127.0.0.1, ::1 and 0.0.0.0 in /proc/net's little-endian hex; other processes' ignored."""
    proc = _fake_proc(tmp_path, [
        ('udp', '0100007F:1CEB', 11, True),                                # 127.0.0.1:7403
        ('udp6', '00000000000000000000000001000000:1CEC', 12, True),       # [::1]:7404
        ('udp', '00000000:1CE8', 13, False),                               # another process's
    ])
    sockets = loopback.bound_sockets(4242, proc)
    listed = [(t, str(a), p) for t, a, p in sockets]
    assert listed == [('udp', '127.0.0.1', 7403), ('udp6', '::1', 7404)]
    assert loopback.non_loopback(sockets) == []
    assert loopback.loopback_refusal(4242, proc) == ''
    wide = _fake_proc(tmp_path / 'wide', [
        ('udp', '0100007F:1CEB', 11, True), ('udp', '00000000:1CE8', 13, True),
        ('tcp', '0F02000A:2328', 14, True)])                               # 10.0.2.15:9000
    line = loopback.loopback_refusal(4242, wide)
    assert line.startswith('refusing to stream: the stream process bound udp 0.0.0.0:7400, '
                           'tcp 10.0.2.15:9000, not only loopback'), line
    assert '\n' not in line


def test_the_stream_environment_takes_the_profile_only_in_localhost_mode_with_fast_dds():
    """LOCALHOST + Fast DDS: the profile, SYSTEM_DEFAULT, no widening variable; else unchanged."""
    caller = {'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST', 'ROS_DOMAIN_ID': '7',
              loopback.TRANSPORT_VARIABLE: 'udp_loopback',
              'ROS_STATIC_PEERS': '192.168.1.5', 'FASTDDS_DEFAULT_PROFILES_FILE': '/x.xml',
              'ROS_LOCALHOST_ONLY': '0', 'FASTDDS_BUILTIN_TRANSPORTS': 'DEFAULT'}
    env = loopback.stream_environment(caller)
    assert env == {'ROS_AUTOMATIC_DISCOVERY_RANGE': 'SYSTEM_DEFAULT', 'ROS_DOMAIN_ID': '7',
                   loopback.TRANSPORT_VARIABLE: 'udp_loopback',
                   'FASTRTPS_DEFAULT_PROFILES_FILE': str(loopback.config_file(loopback.PROFILE)),
                   loopback.PROVE_VARIABLE: '1'}
    assert os.path.exists(env['FASTRTPS_DEFAULT_PROFILES_FILE'])
    unset = {k: v for k, v in env.items() if k != loopback.TRANSPORT_VARIABLE}
    for default in ({k: v for k, v in caller.items() if k != loopback.TRANSPORT_VARIABLE},
                    {**caller, loopback.TRANSPORT_VARIABLE: ''}):     # unset or empty: the same
        expected = {**unset, **{k: v for k, v in default.items()
                                if k == loopback.TRANSPORT_VARIABLE}}
        assert loopback.stream_environment(default) == expected
    for other in ({**caller, 'RMW_IMPLEMENTATION': 'rmw_cyclonedds_cpp'},
                  {**caller, loopback.TRANSPORT_VARIABLE: 'shm'},
                  {**caller, 'ROS_AUTOMATIC_DISCOVERY_RANGE': 'SUBNET'}):
        assert loopback.stream_environment(other) == other


def test_an_unknown_stream_transport_is_one_line_naming_the_variable_and_the_value():
    """Only udp_loopback (also unset or empty) and shm; anything else is refused, not guessed."""
    for value in ('', 'udp_loopback', 'shm'):
        known = {loopback.TRANSPORT_VARIABLE: value}
        assert loopback.transport_refusal(known) == ''
    assert loopback.transport_refusal({}) == ''
    assert loopback.transport_refusal({loopback.TRANSPORT_VARIABLE: 'udp'}) == (
        "PRIMARY_CONTROLLER_STREAM_TRANSPORT='udp': expected one of udp_loopback, shm "
        '(unset: udp_loopback)')


def _run(code, args, env, timeout=60, prefix=()):
    result = subprocess.run([*prefix, sys.executable, '-c', code, *map(str, args)], env=env,
                            capture_output=True, text=True, timeout=timeout)
    assert result.returncode == 0, result.stderr[-2000:]
    return result.stdout.strip().splitlines()[-1]


def test_a_publisher_with_the_stream_environment_binds_loopback_only_and_is_heard():
    """Real processes: every socket on 127.0.0.1; a LOCALHOST reader elsewhere hears it."""
    topic = f'/loopback_probe_{os.getpid()}'
    env = loopback.stream_environment({**os.environ, loopback.TRANSPORT_VARIABLE: 'udp_loopback'})
    assert env['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'SYSTEM_DEFAULT'
    publisher = subprocess.Popen([sys.executable, '-c', PUBLISHER, topic, '8'], env=env,
                                 stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        heard = _run(READER, [topic, '6'], dict(os.environ))
        out, err = publisher.communicate(timeout=30)
    finally:
        publisher.kill()
    sockets = json.loads(out.strip().splitlines()[-1])
    assert sockets and all(address.startswith('127.') for _, address, _ in sockets), sockets
    assert int(heard) > 0


@pytest.mark.skipif(shutil.which('unshare') is None or os.geteuid() != 0,
                    reason='needs unshare and root for a network namespace of its own')
def test_the_proof_names_a_participant_without_the_profile():
    """
    Without the profile Fast DDS binds the wildcard address: the proof refuses it.

    Run in a network namespace whose only interface is loopback (nothing can leave it).
    """
    env = {k: v for k, v in os.environ.items() if k not in loopback.WIDENING}
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'SYSTEM_DEFAULT'
    env.pop('FASTRTPS_DEFAULT_PROFILES_FILE', None)
    code = 'import subprocess; subprocess.run(["ip", "link", "set", "lo", "up"], check=True)\n'
    out = _run(code + PUBLISHER, ['/loopback_wide', '1'], env, prefix=('unshare', '-n'))
    sockets = [(t, loopback.ipaddress.ip_address(a), p) for t, a, p in json.loads(out)]
    wide = loopback.non_loopback(sockets)
    assert wide and any(str(address) == '0.0.0.0' for _, address, _ in wide), sockets


UDP = {loopback.TRANSPORT_VARIABLE: 'udp_loopback'}
BAD_PROFILES = {
    'a wildcard whitelist': ('<address>127.0.0.1</address>', '<address>0.0.0.0</address>',
                             "transport 'loopback_udp' must be UDPv4 with an interfaceWhiteList"),
    'the built-in transports': ('<useBuiltinTransports>false', '<useBuiltinTransports>true',
                                'must set <useBuiltinTransports>false'),
    'another initial peer': ('<initialPeersList>\n            <locator><udpv4><address>127.0.0.1',
                             '<initialPeersList>\n            <locator><udpv4><address>10.0.0.7',
                             "names address '10.0.0.7', not loopback"),
    'a multicast locator': ('</builtin>', '<metatrafficMulticastLocatorList><locator><udpv4>'
                            '<address>239.255.0.1</address></udpv4></locator>'
                            '</metatrafficMulticastLocatorList></builtin>',
                            'has a multicast locator (metatrafficMulticastLocatorList)'),
}


def _stream_child(proc, timeout=60.0):
    """Return the pid of the stream process a controller_node process started."""
    from ros_harness import wait_for
    found = []

    def child():
        for stat in os.listdir('/proc'):
            if stat.isdigit():
                try:
                    cmd = open(f'/proc/{stat}/cmdline', 'rb').read()
                    parent = open(f'/proc/{stat}/stat').read().rsplit(')', 1)[1].split()[1]
                except OSError:
                    continue
                if b'stream_process' in cmd and int(parent) == proc.pid:
                    found.append(int(stat))
                    return True
        return False

    wait_for(child, timeout, 'no stream process')
    return found[0]


def test_the_package_profile_passes_and_each_widening_is_refused_before_start(tmp_path):
    """The static check: the installed profile passes; each way out of loopback is named."""
    profile = loopback.config_file(loopback.PROFILE)
    assert loopback.profile_refusal(profile) == ''
    text = profile.read_text()
    for what, (old, new, reason) in BAD_PROFILES.items():
        assert old in text, what
        bad = tmp_path / f'{what.replace(" ", "_")}.xml'
        bad.write_text(text.replace(old, new, 1))
        assert reason in loopback.profile_refusal(bad), (what, loopback.profile_refusal(bad))
    assert 'cannot be read' in loopback.profile_refusal(tmp_path / 'missing.xml')


def test_the_stream_process_of_a_controller_binds_loopback_only():
    """A real controller_node by default: its stream process has the profile, sockets on 127/8."""
    from ros_harness import start_process, wait_for
    proc = start_process('controller_node', '--ros-args', '-r', f'__ns:=/loop{os.getpid()}',
                         env={loopback.TRANSPORT_VARIABLE: ''})
    try:
        pid = _stream_child(proc)
        env = dict(item.split('=', 1) for item in
                   open(f'/proc/{pid}/environ').read().split('\0') if '=' in item)
        assert env['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'SYSTEM_DEFAULT'
        assert env['FASTRTPS_DEFAULT_PROFILES_FILE'] == str(
            loopback.config_file(loopback.PROFILE))
        wait_for(lambda: len(loopback.bound_sockets(pid)) >= 2, 60, 'no socket')
        sockets = loopback.bound_sockets(pid)
        assert loopback.non_loopback(sockets) == [], sockets
    finally:
        proc.send_signal(2)
        proc.communicate(timeout=30)


def test_a_controller_asked_for_an_unknown_stream_transport_says_it_and_exits_1():
    """PRIMARY_CONTROLLER_STREAM_TRANSPORT=udp (not a value): one line naming it, no stream."""
    from ros_harness import start_process
    proc = start_process('controller_node', env={loopback.TRANSPORT_VARIABLE: 'udp'})
    out, err = proc.communicate(timeout=60)
    lines = [line for line in err.splitlines() if line.strip()]
    assert proc.returncode == 1, err
    assert lines[-1] == ('[primary_controller] cannot start the stream: refusing to stream: '
                         "PRIMARY_CONTROLLER_STREAM_TRANSPORT='udp': expected one of "
                         'udp_loopback, shm (unset: udp_loopback)'), err
    assert 'Traceback' not in err


def test_a_profile_that_could_reach_further_is_refused_and_nothing_starts(tmp_path):
    """PRIMARY_CONTROLLER_STREAM_FASTDDS_PROFILE of a wildcard whitelist: one line, exit 1."""
    text = loopback.config_file(loopback.PROFILE).read_text()
    bad = tmp_path / 'wide.xml'
    bad.write_text(text.replace('<address>127.0.0.1</address>', '<address>0.0.0.0</address>', 1))
    from ros_harness import start_process
    proc = start_process('controller_node', env={**UDP, loopback.PROFILE_VARIABLE: str(bad)})
    out, err = proc.communicate(timeout=60)
    lines = [line for line in err.splitlines() if line.strip()]
    assert proc.returncode == 1, err
    assert lines[-1] == ('[primary_controller] cannot start the stream: refusing to stream: '
                         f"Fast DDS profile {bad}: transport 'loopback_udp' must be UDPv4 with "
                         'an interfaceWhiteList of loopback addresses only'), err
    assert 'Traceback' not in err


@pytest.mark.skipif(shutil.which('unshare') is None or os.geteuid() != 0,
                    reason='needs unshare and root for a network namespace of its own')
def test_the_stream_proves_its_sockets_when_a_profile_slips_through(tmp_path):
    """
    The proof after binding: the built-in transports let through (the check patched out).

    Fast DDS then binds the wildcard address: the stream refuses before its first sample. In a
    network namespace whose only interface is loopback (nothing can leave it).
    """
    text = loopback.config_file(loopback.PROFILE).read_text()
    bad = tmp_path / 'builtin.xml'
    bad.write_text(text.replace('<useBuiltinTransports>false', '<useBuiltinTransports>true', 1))
    shim = tmp_path / 'shim'
    shim.mkdir()
    (shim / 'sitecustomize.py').write_text(
        'from primary_controller.control import loopback\n'
        'loopback.profile_refusal = lambda path: ""\n')
    rest = [p for p in os.environ.get('PYTHONPATH', '').split(os.pathsep) if p]
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(shim)] + rest))
    env.update(UDP)
    env[loopback.PROFILE_VARIABLE] = str(bad)
    from ros_harness import BIN
    result = subprocess.run(
        ['unshare', '-n', 'bash', '-c',
         f'ip link set lo up && exec timeout -s INT 40 {BIN / "controller_node"}'],
        env=env, capture_output=True, text=True, timeout=90)
    assert result.returncode == 1, result.stderr[-2000:]
    last = [line for line in result.stderr.splitlines() if line.strip()][-1]
    assert last.startswith('[primary_controller] cannot start the stream: refusing to stream: '
                           'the stream process bound udp 0.0.0.0:'), result.stderr[-2000:]
