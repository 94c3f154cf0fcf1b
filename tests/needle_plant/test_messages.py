"""needle_plant.messages: what the nodes publish reads back through needle_plant.codecs."""

from __future__ import annotations

import numpy as np

from needle_plant import codecs, messages


def test_estimate_covariances_mark_an_unestimated_orientation_for_the_reader() -> None:
    pos_cov = np.diag([1e-8, 2e-8, 3e-8])
    vel_cov = np.diag([4e-8, 5e-8, 6e-8])
    pose_cov, twist_cov = messages.estimate_covariances(pos_cov, vel_cov)
    np.testing.assert_array_equal(pose_cov[:3, :3], pos_cov)
    np.testing.assert_array_equal(pose_cov[3:, 3:], -np.eye(3))
    np.testing.assert_array_equal(pose_cov[:3, 3:], np.zeros((3, 3)))
    np.testing.assert_array_equal(twist_cov[:3, :3], vel_cov)
    assert not np.any(twist_cov[3:, :]) and not np.any(twist_cov[:, 3:])
    p, v = [0.001, 0.002, 0.05], [0.0, 0.0, 0.002]
    odom = messages.odometry(10, 'tip', p, messages.IDENTITY, pose_cov, v, twist_cov)
    got_p, got_v, rotation = codecs.estimate(odom)
    np.testing.assert_array_equal(got_p, p)
    np.testing.assert_array_equal(got_v, v)
    assert rotation is None

    rot_cov = np.diag([1e-4, 2e-4, 3e-4])
    pose_cov, _ = messages.estimate_covariances(pos_cov, vel_cov, rot_cov)
    np.testing.assert_array_equal(pose_cov[3:, 3:], rot_cov)
    odom = messages.odometry(10, 'tip', p, messages.IDENTITY, pose_cov, v, twist_cov)
    np.testing.assert_array_equal(codecs.estimate(odom)[2], np.eye(3))
