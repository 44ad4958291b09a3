"""Frames of a recorded crawl, rendered headless: the recorded torso pose and measured joint
angles replayed into a PyBullet DIRECT scene of the robot's URDF, drawn by PyBullet's CPU
renderer (ER_TINY_RENDERER: no display, no GPU). The pose is the simulator's ground truth:
used here to draw, never to control."""

from __future__ import annotations

import numpy as np

from crawld.robots import Robot

WIDTH, HEIGHT = 480, 360


def cycle_times(t: np.ndarray, y_larm: np.ndarray, k: int = 4) -> np.ndarray:
    """k times evenly through the last whole LArm cycle (swing onset to swing onset); without
    one, k times evenly through the last quarter of the run."""
    from crawld.core import phase

    on = phase.swing_onsets(t, y_larm)
    if on.size >= 2:
        t0, t1 = on[-2], on[-1]
    else:
        t0, t1 = t[0] + 0.75 * (t[-1] - t[0]), t[-1]
    return t0 + (t1 - t0) * np.arange(k) / k


class Scene:
    """One robot in a DIRECT PyBullet client over a grey floor with lines every 0.25 m."""

    def __init__(self, robot: Robot):
        import pybullet as p

        self.p, self.robot = p, robot
        self.c = c = p.connect(p.DIRECT)
        try:
            self.body = p.loadURDF(robot.urdf, flags=p.URDF_USE_IMPLICIT_CYLINDER,
                                   physicsClientId=c)
            info = p.getDynamicsInfo(self.body, -1, physicsClientId=c)
            self.inertial = (info[3], info[4])  # base inertial frame in the URDF base frame
            self.joints = []  # (pybullet index, body-order index)
            for j in range(p.getNumJoints(self.body, physicsClientId=c)):
                name = p.getJointInfo(self.body, j, physicsClientId=c)[1].decode()
                if name in robot.index:
                    self.joints.append((j, robot.index[name]))
            self._floor()
        except Exception:
            p.disconnect(c)
            raise

    def _floor(self) -> None:
        p, c = self.p, self.c
        floor = p.createVisualShape(p.GEOM_BOX, halfExtents=[20, 20, 0.005],
                                    rgbaColor=[0.82, 0.82, 0.80, 1], physicsClientId=c)
        p.createMultiBody(0, baseVisualShapeIndex=floor, basePosition=[0, 0, -0.005],
                          physicsClientId=c)
        line = p.createVisualShape(p.GEOM_BOX, halfExtents=[0.004, 1.5, 0.001],
                                   rgbaColor=[0.55, 0.55, 0.55, 1], physicsClientId=c)
        # short lines across the crawl direction, every 0.25 m: the distance covered shows (a
        # floor-wide grid aliases into noise far off in the tiny renderer)
        for k in range(-8, 81):
            p.createMultiBody(0, baseVisualShapeIndex=line, basePosition=[k * 0.25, 0, 0.0005],
                              physicsClientId=c)

    def pose(self, pose7: np.ndarray, q: np.ndarray) -> None:
        p, c = self.p, self.c
        pos, orn = p.multiplyTransforms(pose7[:3].tolist(), pose7[3:7].tolist(), *self.inertial)
        p.resetBasePositionAndOrientation(self.body, pos, orn, physicsClientId=c)
        for j, i in self.joints:
            p.resetJointState(self.body, j, float(q[i]), physicsClientId=c)

    def size(self) -> float:
        """The body's largest extent now, m (frames the camera)."""
        lo, hi = self.p.getAABB(self.body, -1, physicsClientId=self.c)
        for j, _ in self.joints:
            a, b = self.p.getAABB(self.body, j, physicsClientId=self.c)
            lo, hi = np.minimum(lo, a), np.maximum(hi, b)
        return float(np.max(np.asarray(hi) - np.asarray(lo)))

    def image(self, target, heading_deg: float, distance: float) -> np.ndarray:
        """(HEIGHT, WIDTH, 3) uint8, the camera looking at target from the robot's left, a little
        ahead (three-quarter view)."""
        p = self.p
        view = p.computeViewMatrixFromYawPitchRoll(
            cameraTargetPosition=list(target), distance=distance, yaw=heading_deg + 35.0,
            pitch=-18.0, roll=0.0, upAxisIndex=2)
        proj = p.computeProjectionMatrixFOV(fov=45, aspect=WIDTH / HEIGHT, nearVal=0.02,
                                            farVal=50.0)
        _, _, rgba, _, _ = p.getCameraImage(WIDTH, HEIGHT, view, proj,
                                            renderer=p.ER_TINY_RENDERER,
                                            lightDirection=[1, 1, 2], shadow=0,
                                            physicsClientId=self.c)
        return np.asarray(rgba, dtype=np.uint8).reshape(HEIGHT, WIDTH, 4)[:, :, :3]

    def close(self) -> None:
        self.p.disconnect(self.c)


def frames(robot: Robot, t: np.ndarray, pose: np.ndarray, q: np.ndarray,
           times: np.ndarray) -> list[np.ndarray]:
    """The robot at each of `times` (the recorded sample nearest each), one camera distance for
    all (from the robot's size in the first), following the torso."""
    from crawld.telemetry.summary import heading

    scene = Scene(robot)
    try:
        idx = [int(np.argmin(np.abs(t - s))) for s in times]
        scene.pose(pose[idx[0]], q[idx[0]])
        distance = 1.6 * max(scene.size(), 0.2)
        h = float(np.degrees(heading(pose[idx[0]][None, 3:7])[0]))
        out = []
        for i in idx:
            scene.pose(pose[i], q[i])
            target = (pose[i, 0], pose[i, 1], 0.5 * pose[i, 2])
            out.append(scene.image(target, h, distance))
        return out
    finally:
        scene.close()
