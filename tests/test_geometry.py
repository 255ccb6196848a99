"""One geometry: the controller's leg kinematics (from quadturn.robot, read off the URDF) put the feet exactly where
DART's model of the same URDF has them, for any joint configuration."""

import numpy as np

from quadturn.controller import kinematics
from quadturn.plant import Plant
from quadturn.robot import FORE, LEGS, SIDE, default


def test_controller_fk_matches_dart_feet_in_trunk_frame():
    r = default()
    rng = np.random.default_rng(7)
    legs = {leg: kinematics.leg_functions(r.thigh, r.shank, r.abd_offset, SIDE[leg])[0] for leg in LEGS}
    for _ in range(5):
        q = rng.uniform(np.tile([-0.5, -1.2, -2.4], 4), np.tile([0.5, 1.2, -0.2], 4))
        plant = Plant(q0=q, base_xyz=(0.3, -0.2, 1.5), yaw0=0.4)  # in the air: nothing touches
        feet_world = plant.read("foot_pos").reshape(4, 3)
        pos = plant.read("pos")
        yaw = plant.read("rpy")[2]
        c, s = np.cos(yaw), np.sin(yaw)
        to_trunk = np.array([[c, s, 0], [-s, c, 0], [0, 0, 1]])
        for j, leg in enumerate(LEGS):
            hip = np.array([FORE[leg] * r.hip_x, SIDE[leg] * r.hip_y, 0.0])
            expected = hip + np.array(legs[leg](q[3 * j : 3 * j + 3])).ravel()
            np.testing.assert_allclose(to_trunk @ (feet_world[j] - pos), expected, atol=1e-12)
