# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""compare_run on a recorded paper run (made by the demo's own code path) and doctored copies."""
import json

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap.writer import Writer
from rclpy.serialization import deserialize_message, serialize_message
from sensor_msgs.msg import JointState

from chains import planar_chain
from primary_controller.review import compare_run, run_file
from primary_controller.review.comparison import compare, RecordedRun, reference, verdict
from primary_controller.review.run_file import JOINT_STATES
from primary_controller.core.planner import plan_line, tip_pose
from primary_controller.ros.messages import stamp_ns


@pytest.fixture(scope='module')
def demo(demo_run_dir):
    """Return the demo run (conftest.demo_run_dir: the demo's own code path)."""
    return demo_run_dir


def test_demo_outputs(demo):
    out, mcap_file = demo
    report = json.loads((out / 'compare.json').read_text())
    assert report['pass'] is True
    assert report['facts']['samples_recorded'] == report['facts']['samples_expected'] == 1151
    assert report['facts']['reference'].startswith('closed form eq. (20)-(24)')
    for name in ('fig3_M1m.png', 'fig4_M2m.png', 'torque_terms.png', 'joint_motion.png',
                 'path.png'):
        assert (out / 'figures' / name).read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
    assert 'PASS' in (out / 'compare.txt').read_text()


def test_recorded_paper_run_passes(demo, tmp_path, capsys):
    _, mcap_file = demo
    assert compare_run.main([str(mcap_file), '--json', str(tmp_path / 'r.json')]) == 0
    report = json.loads((tmp_path / 'r.json').read_text())
    joints = {j['name']: j for j in report['joints']}
    assert joints['joint1']['max_error'] < 1e-9
    assert joints['joint1']['peak'] == pytest.approx(1.166861, abs=1e-6)
    assert joints['joint1']['minimum'] == pytest.approx(-1.243215, abs=1e-6)
    assert joints['joint1']['minimum_t'] == pytest.approx(0.924, abs=1e-9)
    assert report['facts']['missing_samples'] == []


def copy_mcap(src, dst, rows_of):
    """
    Copy an MCAP file through rows_of.

    rows_of(messages) yields the rows to write: (schema, channel, log_time, data, publish_time,
    sequence).
    """
    with open(src, 'rb') as f_in, open(dst, 'wb') as f_out:
        messages = list(make_reader(f_in).iter_messages())
        writer = Writer(f_out)
        writer.start(profile='ros2', library='test')
        schemas, channels = {}, {}
        for schema, channel, log_time, data, publish_time, sequence in rows_of(messages):
            if schema.id not in schemas:
                schemas[schema.id] = writer.register_schema(schema.name, schema.encoding,
                                                            schema.data)
            if channel.id not in channels:
                channels[channel.id] = writer.register_channel(
                    channel.topic, channel.message_encoding, schemas[schema.id],
                    dict(channel.metadata))
            writer.add_message(channels[channel.id], log_time, data, publish_time, sequence)
        writer.finish()


def doctor(src, dst, change=None, drop=None, cut=None):
    """
    Copy an MCAP file.

    JointState sample `change` (index in the run) gets effort[0] + 1e-3 N m, sample `drop` is left
    out, and so are samples from `cut` on. Returns the (stamp ns) of the touched samples.
    """
    from nav_msgs.msg import Path
    touched = {}

    def rows_of(messages):
        plan_t0 = None
        for _, channel, message in messages:
            if channel.topic == '/primary_controller/planned_path':
                plan_t0 = stamp_ns(deserialize_message(message.data, Path).poses[0].header.stamp)
        for schema, channel, message in messages:
            data = message.data
            if channel.topic == '/primary_controller/joint_states':
                msg = deserialize_message(data, JointState)
                k = round((stamp_ns(msg.header.stamp) - plan_t0) / 1e6)
                if k == drop or cut is not None and k >= cut:
                    touched['drop'] = k
                    continue
                if k == change:
                    msg.effort = [msg.effort[0] + 1e-3] + list(msg.effort[1:])
                    data = serialize_message(msg)
                    touched['change'] = k
            yield schema, channel, message.log_time, data, message.publish_time, \
                message.sequence

    copy_mcap(src, dst, rows_of)
    return touched


def test_doctored_torque_fails_naming_joint_time_and_sample(demo, tmp_path, capsys):
    _, mcap_file = demo
    bad = tmp_path / 'torque.mcap'
    assert doctor(mcap_file, bad, change=500) == {'change': 500}
    assert compare_run.main([str(bad)]) == 1
    out = capsys.readouterr().out
    assert "FAIL: joint 'joint1': |recorded - reference| = 0.001 N m > tolerance 1e-06 at " \
           't = 0.500000 s (sample 500)' in out


def test_dropped_sample_fails_naming_it(demo, tmp_path, capsys):
    _, mcap_file = demo
    bad = tmp_path / 'dropped.mcap'
    assert doctor(mcap_file, bad, drop=777) == {'drop': 777}
    assert compare_run.main([str(bad)]) == compare_run.EXIT_INCOMPLETE   # was 1: a hole
    out = capsys.readouterr().out
    assert out.splitlines()[0] == ('incomplete run: 1 sample lost (DDS) (sample 777) (from the '
                                   'data)')
    assert 'FAIL: 1 sample(s) missing, first: sample 777 (t = 0.777000 s)' in out
    assert '1150 of 1151 samples recorded, 1 missing' in out


def test_both_doctored_report_both(demo, tmp_path, capsys):
    _, mcap_file = demo
    bad = tmp_path / 'both.mcap'
    doctor(mcap_file, bad, change=100, drop=101)
    assert compare_run.main([str(bad)]) == compare_run.EXIT_INCOMPLETE
    out = capsys.readouterr().out
    assert 'sample 101' in out and 'sample 100' in out


def test_a_run_cut_short_says_incomplete_run_first_from_the_data(demo, tmp_path, capsys):
    """No recorder metadata (e.g. a recovered file): the last sample comes before t_end."""
    _, mcap_file = demo
    cut = tmp_path / 'cut.mcap'
    doctor(mcap_file, cut, cut=600)
    assert compare_run.main([str(cut)]) == compare_run.EXIT_INCOMPLETE == 3
    out = capsys.readouterr().out.splitlines()
    assert out[0] == ('incomplete run: 600 of 1151 samples recorded; none after sample 599 '
                      '(t = 0.599 s of 1.150 s) (from the data)'), out
    assert any(line.startswith('FAIL: 551 sample(s) missing, first: sample 600') for line in out)


def test_a_run_marked_incomplete_by_the_recorder_says_so_first(demo, tmp_path, capsys):
    """The metadata.yaml next to the file (if it names it) or the file's rosbag2 record."""
    from primary_controller.recording import rosbag2
    _, mcap_file = demo
    bag = tmp_path / 'bag'
    bag.mkdir()
    copy = bag / 'bag_0.mcap'
    copy.write_bytes(mcap_file.read_bytes())       # all samples in: only the metadata says it
    detail = 'incomplete: 1151 of 2000 samples recorded; none after sample 1150: x'
    custom = {'primary_controller.run': 'incomplete', 'primary_controller.run_detail': detail}
    rosbag2.write_metadata_yaml(bag, rosbag2.bag_metadata('other_0.mcap', [], 0, 0, 0, custom))
    assert compare_run.main([str(copy)]) == 0     # metadata.yaml of another file: not ours
    capsys.readouterr()
    rosbag2.write_metadata_yaml(bag, rosbag2.bag_metadata('bag_0.mcap', [], 0, 0, 0, custom))
    assert compare_run.main([str(copy), '--json', str(tmp_path / 'r.json')]) == 3
    out = capsys.readouterr().out.splitlines()
    assert out[0] == ('incomplete run: 1151 of 2000 samples recorded; none after sample 1150: '
                      'x (recorder metadata)')
    assert out[-1].startswith('PASS')               # the recorded part still compares
    report = json.loads((tmp_path / 'r.json').read_text())
    assert report['complete'] is False and report['incomplete'].startswith('1151 of 2000')
    assert run_file.recorder_custom_data(mcap_file)['primary_controller.run'] == 'complete'


def with_earlier_plan(src, dst, shift_s=10.0):
    """Copy an MCAP file with the plan repeated shift_s earlier, logged at the file's start."""
    from nav_msgs.msg import Path

    def rows_of(messages):
        first_log = min(m.log_time for _, _, m in messages)
        for schema, channel, message in messages:
            if channel.topic == '/primary_controller/planned_path':
                old = deserialize_message(message.data, Path)
                for stamp in [old.header.stamp] + [pose.header.stamp for pose in old.poses]:
                    stamp.sec, stamp.nanosec = divmod(stamp_ns(stamp) - int(shift_s * 1e9),
                                                      10 ** 9)
                yield schema, channel, first_log, serialize_message(old), first_log, 0
            yield schema, channel, message.log_time, message.data, message.publish_time, \
                message.sequence

    copy_mcap(src, dst, rows_of)


def test_a_latched_earlier_plan_is_not_a_run(demo, tmp_path, capsys):
    """
    A recorder started after a motion receives its latched plan first: not run 0 of the file.

    The recorder opens no run for it (RunSplitter.new_run); compare_run used to take it as the
    first run, found none of its samples, and ended in an IndexError traceback.
    """
    _, mcap_file = demo
    copy = tmp_path / 'latched.mcap'
    with_earlier_plan(mcap_file, copy)
    assert compare_run.main([str(copy), '--json', str(tmp_path / 'r.json')]) == 0
    report = json.loads((tmp_path / 'r.json').read_text())
    assert report['facts']['samples_recorded'] == report['facts']['samples_expected'] == 1151
    capsys.readouterr()
    assert compare_run.main([str(copy), '--run-index', '1']) == compare_run.EXIT_UNREADABLE
    assert capsys.readouterr().err.strip() == (
        f'compare_run: {copy}: run 1 requested, the file has 1 plan(s) (and 1 received after '
        'its end, none of its samples in the file: not a run)')


def test_a_plan_delivered_after_its_end_is_a_run_when_its_samples_are_in(demo, tmp_path,
                                                                         capsys):
    """The recorder makes a run of a plan delivered late (late_plan_s): so does compare_run."""
    from nav_msgs.msg import Path
    _, mcap_file = demo

    def rows_of(messages):    # the plan message logged 1.8 s after its end
        for schema, channel, message in messages:
            log_time = message.log_time
            if channel.topic == '/primary_controller/planned_path':
                plan = deserialize_message(message.data, Path)
                log_time = stamp_ns(plan.poses[-1].header.stamp) + 1_800_000_000
            yield schema, channel, log_time, message.data, message.publish_time, \
                message.sequence

    late = tmp_path / 'late.mcap'
    copy_mcap(mcap_file, late, rows_of)
    assert compare_run.main([str(late)]) == 0
    assert capsys.readouterr().out.splitlines()[-1].startswith('PASS')


def test_a_run_without_any_sample_fails_as_incomplete(demo, tmp_path, capsys):
    """Every sample lost: exit 3 with the reason, not a traceback (an IndexError before)."""
    _, mcap_file = demo
    empty = tmp_path / 'empty.mcap'
    doctor(mcap_file, empty, cut=0)
    assert compare_run.main([str(empty)]) == compare_run.EXIT_INCOMPLETE
    out = capsys.readouterr().out.splitlines()
    assert out[0] == ('incomplete run: no sample of the 1151 planned is in the file '
                      '(from the data)'), out
    assert any(line.startswith('FAIL: 1151 sample(s) missing, first: sample 0') for line in out)


def test_the_run_file_is_opened_once(demo, tmp_path, monkeypatch, capsys):
    """Its channels, the recorder's metadata record and the messages: one open, one reader."""
    _, mcap_file = demo
    opened, real_open = [], open

    def counting_open(file, *args, **kwargs):
        opened.append(str(file))
        return real_open(file, *args, **kwargs)

    monkeypatch.setattr(run_file, 'open', counting_open, raising=False)
    assert compare_run.main([str(mcap_file), '--json', str(tmp_path / 'r.json')]) == 0
    assert opened.count(str(mcap_file)) == 1, opened


def test_dynamics_are_decoded_once_by_joint_name(demo, tmp_path):
    """~/dynamics with its joints in another order: q'' and the terms by name, as in the CSV."""
    from trajectory_msgs.msg import JointTrajectory
    _, mcap_file = demo

    def rows_of(messages):
        for schema, channel, message in messages:
            data = message.data
            if channel.topic == '/primary_controller/dynamics':
                msg = deserialize_message(data, JointTrajectory)
                msg.joint_names = list(reversed(msg.joint_names))
                for point in msg.points:
                    for attr in ('positions', 'velocities', 'accelerations', 'effort'):
                        setattr(point, attr, list(reversed(list(getattr(point, attr)))))
                data = serialize_message(msg)
            yield schema, channel, message.log_time, data, message.publish_time, \
                message.sequence

    swapped_file = tmp_path / 'swapped.mcap'
    copy_mcap(mcap_file, swapped_file, rows_of)
    run, swapped = run_file.load_run(str(mcap_file)), run_file.load_run(str(swapped_file))
    assert run.ddq.shape == (1151, 2) and run.terms.shape == (1151, 4, 2)
    np.testing.assert_array_equal(run.ddq, run.dynamics[:, 2])
    np.testing.assert_array_equal(run.terms, run.dynamics[:, 4:])
    for field in ('ddq', 'terms', 'dynamics'):
        np.testing.assert_array_equal(getattr(swapped, field), getattr(run, field))


def test_unreadable_file_exits_2(tmp_path, capsys):
    junk = tmp_path / 'junk.mcap'
    junk.write_bytes(b'not an mcap file')
    assert compare_run.main([str(junk)]) == 2
    assert 'junk.mcap' in capsys.readouterr().err


def test_general_engine_reference_for_another_robot():
    """Not the paper's robot: the reference is the engine on eq. (14)-(15) from the plan."""
    model = planar_chain().model()
    q0 = np.array([0.3, 0.6, 0.4])
    x0 = tip_pose(model, q0)[0]
    plan = plan_line(model, q0, x0, x0 + np.array([-0.05, 0.04, 0.0]), 0.5)
    t_ns = 10 ** 18 + np.round(plan.t * 1e9).astype(np.int64)
    run = RecordedRun('planar', model, 1000.0, t_ns, plan.x, plan.R, t_ns, t_ns, plan.q,
                      plan.dq, plan.terms.Q)
    ref = reference(run)
    assert ref.route == 'core.dynamics matrix route eq. (7)-(13)'
    np.testing.assert_allclose(ref.Q, plan.terms.Q, atol=1e-9)
    facts, joints = compare(run, ref)
    ok, reason = verdict(facts, joints, 1e-6)
    assert ok, reason
    doctored = RecordedRun('planar', model, 1000.0, t_ns, plan.x, plan.R, t_ns[:-1],
                           t_ns[:-1], plan.q[:-1], plan.dq[:-1], plan.terms.Q[:-1])
    ok, reason = verdict(*compare(doctored, reference(doctored)), 1e-6)
    assert not ok and 'sample 500' in reason


def test_robots_of_a_file_by_namespace():
    """A robot is NS/primary_controller/planned_path or .../model_parameters; root: '/'."""
    topics = {JOINT_STATES, '/primary_controller/planned_path', '/diagnostics',
              '/left/primary_controller/model_parameters', '/a/b/primary_controller/planned_path',
              '/left/primary_controller/planned_path', '/other/planned_path'}
    assert run_file.robot_namespaces(topics) == ['/', '/a/b', '/left']
    assert run_file.robot_namespaces({'/primary_controller/joint_states'}) == []
    assert [run_file.normalize_namespace(n) for n in ('left', '/left/', '/', '', 'a/b')] == [
        '/left', '/left', '/', '/', '/a/b']
    assert run_file.robot_topics('/left')[JOINT_STATES] == '/left/primary_controller/joint_states'
    assert run_file.robot_topics('/') == {t: t for t in run_file.robot_topics('/')}


def test_readme_figures_show_the_current_model():
    """
    docs/figures (figures 3 and 4 in the README) were made from the model as it is now.

    `make figures` regenerates them and this digest when the URDF or the parameters change.
    """
    from conftest import REPO
    from primary_controller.review.demo_run import model_digest
    stored = (REPO / 'docs' / 'figures' / 'model.sha256').read_text().strip()
    assert stored == model_digest(), 'the paper model changed: run `make figures`'
