"""The daemon's odometry: crawld.core.odometry fed from the sensor sample, the robot's contact
kinematics (Robot.contact_points) and the CPG's phase. Never the sample's ground-truth pose.

Which limbs are planted: a limb whose contact flag is set (the simulated robots and any robot
with hand / knee contact sensing; the flags are trusted once one of the robot's contacts has
been reported) and whose CPG cell is in stance (y > 0: a knee dragged on the floor in swing
touches it without carrying the robot). A robot that reports none of them (a real NAO: FSRs
only under the feet) plants a limb by its cell's phase alone, while crawling.
"""

from __future__ import annotations

import numpy as np

from crawld.config import Config
from crawld.core import gaits
from crawld.core.cpg import Cpg
from crawld.core.odometry import Odometry, stance_weight1
from crawld.link.protocol import CONTACT_BITS, Sensor
from crawld.robots import Robot


class OdomTracker:
    def __init__(self, robot: Robot, dt: float, window_max_s: float):
        self.robot = robot
        self.odom = Odometry(robot.contact_radii, dt, window_max_s)
        self._mask = sum(1 << CONTACT_BITS.index(n) for n in robot.contact_names)
        self._limbs = [(CONTACT_BITS.index(n), gaits.LIMBS.index(c))
                       for n, c in zip(robot.contact_names, robot.contact_cells)]
        self._weight = np.zeros(len(self._limbs))
        self._frames = np.zeros((len(robot.contact_names), 4, 4))
        self.sensed = False  # has the robot ever reported one of these contacts?
        self._t_last = -np.inf  # robot time of the last sample
        self._warm_up(dt, window_max_s)

    def _warm_up(self, dt: float, window_max_s: float) -> None:
        """Compile (or load from numba's cache) the kinematics and the odometry's kernels now,
        on a throwaway estimator: a first compile on the first control tick holds the GIL for
        seconds, long enough for the zenoh link's lease to lapse under a lockstep run."""
        frames = self.robot.contact_points(self.robot.crawl(), self._frames).copy()
        scratch = Odometry(self.robot.contact_radii, dt, window_max_s)
        for _ in range(2):
            scratch.update(frames, np.ones(len(frames)), 0.0, 0.0, 0.0, 1.0)

    @classmethod
    def of(cls, robot: Robot, cfg: Config) -> OdomTracker | None:
        """The robot's odometry; None for a robot that does not say where it touches the floor
        (no Robot.contact_points): status and state then carry `odom` null."""
        if robot.contact_points is None:
            return None
        return cls(robot, 1.0 / cfg.loop.rate_hz, cfg.imu.window_max_s)

    def update(self, s: Sensor, cpg: Cpg, crawling: bool, heading: float, window_s: float) -> None:
        """One control tick's sample. Robot time going backwards is a robot started again
        (a sim reset): odometry from the origin. A bridge lost and back is the same robot: the
        odometry goes on (the gap is one long sample, planted limbs still count)."""
        if s.sim_time < self._t_last:
            self.odom.reset()
        self._t_last = s.sim_time
        frames = self.robot.contact_points(s.q, self._frames)
        contacts = int(s.contacts)
        self.sensed = self.sensed or bool(contacts & self._mask)
        x, y, weight = cpg.x, cpg.y, self._weight
        # plain floats over a handful of limbs: numpy's per-call cost is the tick's budget
        for k, (bit, cell) in enumerate(self._limbs):
            touching = bool(contacts >> bit & 1) if self.sensed else crawling
            if not touching:
                weight[k] = 0.0
            elif crawling:  # stance only, most where the support is firmest
                weight[k] = stance_weight1(float(x[cell]), float(y[cell]))
            else:  # between crawls (posture, paused) the phase says nothing: every touching limb
                weight[k] = 1.0
        self.odom.update(frames, weight, float(s.imu_angle[0]), float(s.imu_angle[1]), heading,
                         window_s)
