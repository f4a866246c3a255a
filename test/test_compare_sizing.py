# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
compare_run's motor sizing and --csv export on the recorded paper run (issue 13, item 4).

The run is the demo's (conftest.demo_run_dir: real controller_node, recorder_node and
plan_trajectory processes). The sizing figures are computed here by hand from the samples in
the file (read with mcap and rclpy, not through compare_run): peaks by max, RMS and energies by
the trapezoid rule written out sample by sample. The CSV is read back with the csv module and
must give the bag's values bit for bit.
"""
import csv
import json
import math
import struct

import pytest
from mcap.reader import make_reader
from nav_msgs.msg import Path
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory

from primary_controller.review import compare_run
from primary_controller.ros.messages import stamp_ns

JOINTS = ('joint1', 'joint2')
FIELDS = ('q', 'dq', 'ddq', 'Q', 'inertial', 'coriolis', 'centrifugal', 'gravity')


def run_messages(mcap_file):
    """Return (t_start ns, JointStates, dynamics) of the plan's window, each by stamp."""
    with open(mcap_file, 'rb') as f:
        messages = [(c.topic, m.data) for _, c, m in make_reader(f).iter_messages()]
    (plan,) = [deserialize_message(d, Path) for t, d in messages
               if t == '/primary_controller/planned_path']
    t0, t1 = stamp_ns(plan.poses[0].header.stamp), stamp_ns(plan.poses[-1].header.stamp)

    def window(topic, cls):
        msgs = [deserialize_message(d, cls) for t, d in messages if t == topic]
        return sorted((m for m in msgs if t0 <= stamp_ns(m.header.stamp) <= t1),
                      key=lambda m: stamp_ns(m.header.stamp))
    dynamics = window('/primary_controller/dynamics', JointTrajectory)
    return t0, window('/primary_controller/joint_states', JointState), dynamics


@pytest.fixture(scope='module')
def paper_run(demo_run_dir):
    _, mcap_file = demo_run_dir
    return mcap_file, run_messages(mcap_file)


def test_motor_sizing_of_the_recorded_paper_run_by_hand(paper_run, tmp_path, capsys):
    mcap_file, (t0, js, _) = paper_run
    assert len(js) == 1151
    assert compare_run.main([str(mcap_file), '--json', str(tmp_path / 'r.json')]) == 0
    printed = capsys.readouterr().out.splitlines()
    report = json.loads((tmp_path / 'r.json').read_text())
    sizing = report['motor_sizing']
    assert sizing['samples'] == 1151
    rows = {row['joint']: row for row in sizing['joints']}
    assert list(rows) == list(JOINTS)
    t = [(stamp_ns(m.header.stamp) - t0) / 1e9 for m in js]
    duration = t[-1] - t[0]
    assert duration == 1.15
    for j, name in enumerate(JOINTS):
        Q = [m.effort[j] for m in js]
        dq = [m.velocity[j] for m in js]
        square = delivered = regenerated = 0.0
        for k in range(len(t) - 1):
            h = t[k + 1] - t[k]
            square += 0.5 * h * (Q[k] ** 2 + Q[k + 1] ** 2)
            p0, p1 = Q[k] * dq[k], Q[k + 1] * dq[k + 1]
            delivered += 0.5 * h * (max(p0, 0.0) + max(p1, 0.0))
            regenerated += 0.5 * h * (min(p0, 0.0) + min(p1, 0.0))
        row = rows[name]
        assert row['peak_torque'] == max(abs(v) for v in Q)
        assert row['peak_speed'] == max(abs(v) for v in dq)
        assert row['peak_power'] == max(abs(a * b) for a, b in zip(Q, dq))
        assert math.isclose(row['rms_torque'], math.sqrt(square / duration), rel_tol=1e-12)
        assert math.isclose(row['positive_energy'], delivered, rel_tol=1e-12)
        assert math.isclose(row['regenerated_energy'], regenerated, rel_tol=1e-12)
        assert row['units'] == {'peak_torque': 'N m', 'rms_torque': 'N m',
                                'peak_speed': 'rad/s', 'peak_power': 'W',
                                'positive_energy': 'J', 'regenerated_energy': 'J'}
        (line,) = [line for line in printed if line.startswith(f'{name}  ')
                   and line.endswith('N m, rad/s, W, J')]
        assert line.split()[1:7] == [f'{row[k]:.6g}' for k in (
            'peak_torque', 'rms_torque', 'peak_speed', 'peak_power', 'positive_energy',
            'regenerated_energy')]
    # The paper's table: |min Q| of joint 1 is its peak; horizontal, rest to rest: the work of
    # both motors together is the change of kinetic energy, zero (to the trapezoid rule).
    assert rows['joint1']['peak_torque'] == pytest.approx(1.243215, abs=1e-6)
    net = sum(r['positive_energy'] + r['regenerated_energy'] for r in rows.values())
    assert abs(net) < 1e-6 * sum(r['positive_energy'] for r in rows.values())
    assert 'motor sizing over the 1151 recorded samples (energies by the trapezoid rule):' \
        in printed
    assert printed[-1].startswith('PASS')


def bits(values):
    return struct.pack(f'<{len(values)}d', *values)


def test_csv_round_trip_is_bit_for_bit(paper_run, tmp_path, capsys):
    mcap_file, (t0, _, dyn) = paper_run
    out = tmp_path / 'run.csv'
    assert compare_run.main([str(mcap_file), '--csv', str(out)]) == 0
    assert f'csv: {out} (1151 samples)' in capsys.readouterr().out.splitlines()
    with open(out, newline='', encoding='utf-8') as f:
        header, *rows = list(csv.reader(f))
    assert header == ['t'] + [f'{j}.{field}' for j in JOINTS for field in FIELDS]
    assert len(rows) == len(dyn) == 1151
    for row, msg in zip(rows, dyn):
        t = (stamp_ns(msg.header.stamp) - t0) / 1e9
        assert float(row[0]) == t and row[0] == repr(t)
        state, terms = msg.points[0], msg.points[1:5]
        expected = []
        for j in range(len(JOINTS)):
            expected += [state.positions[j], state.velocities[j], state.accelerations[j],
                         state.effort[j]] + [term.effort[j] for term in terms]
        values = [float(cell) for cell in row[1:]]
        assert bits(values) == bits(expected)
        assert all(cell == repr(value) for cell, value in zip(row[1:], expected))
    assert rows[0][0] == '0.0' and float(rows[-1][0]) == 1.15
