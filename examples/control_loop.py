"""Your own control loop: the learned skill as a 100 Hz controller on a Franka Panda.

    python examples/control_loop.py

The shape of a ROS node, without ROS: once per tick, read the end effector's position, call
``policy.step`` with it, send the target, and let the arm move until the next tick. Here the
arm is the Panda in PyBullet (headless) and "send" is an IK solve and the motors' targets. On a
real robot the same three lines sit in the timer callback, with the position from ``/tf`` or
``/joint_states`` and the target sent to a Cartesian or joint controller.
"""

import numpy as np
from hmmr_bullet.robot.bullet import p  # pybullet, loaded quietly

from hmmr_bullet import Scenario, TrajectoryModel
from hmmr_bullet.robot import Arm, WorkspaceMap, describe

RATE = 100.0  # Hz, the control loop's tick

sc = Scenario.load("v_shape")
demos = sc.demonstrations(seed=0)
model = TrajectoryModel(n_states=10, random_state=0).fit(demos.positions, dt=demos.dt, velocities=demos.velocities,
                                                         labels=demos.labels)
model.type_names_ = tuple(sc.type_names)  # so that policy.type_ says "left" / "right"

robot = describe("panda")
# scenario units <-> metres in the Panda's reachable box (the V drawn on its y-z plane)
wmap = WorkspaceMap.fit([t.dense() for t in sc.types], centre=robot.workspace_centre, size=robot.workspace_size)

with Arm(robot) as arm:
    for start in ([1.7, 1.0], [2.3, 1.0]):  # left of the V's middle, then right of it
        arm.reset_home()
        q, _ = arm.ik_with_restart(wmap.to_world(np.array(start)), arm.arm_state()[0])
        arm.set_arm(q)
        policy = model.policy("hmmr").reset(start)
        steps_per_tick = int(round(arm.sim_rate / RATE))
        for tick in range(sc.n_steps):
            measured = arm.ee_position()  # 1. read where the arm is (m, base frame)
            x_next, _ = policy.step(wmap.to_scenario(measured))  # 2. one step of the policy (model units)
            now = arm.arm_state()  # PyBullet's IK moves the simulated joints while it searches:
            q, _ = arm.solve(wmap.to_world(x_next), q)  # 3. send the target: IK, then the motors
            arm.set_arm(*now)  # the arm is put back where the physics had it
            p.setJointMotorControlArray(arm.body_id, arm.arm_joint_indices, p.POSITION_CONTROL,
                                        targetPositions=q.tolist(), targetVelocities=((q - now[0]) * RATE).tolist(),
                                        positionGains=[arm.position_gain] * arm.dof,
                                        velocityGains=[arm.velocity_gain] * arm.dof, forces=arm.max_force,
                                        physicsClientId=arm.client_id)
            for _ in range(steps_per_tick):  # the arm moves until the next tick
                p.stepSimulation(physicsClientId=arm.client_id)
        goal = wmap.to_world(sc.types[sc.type_index(policy.type_)].at(np.array([1.0]))[0])
        print(f"start {start}: followed {policy.type_}, ended {np.linalg.norm(arm.ee_position() - goal) * 1000:.1f} mm "
              f"from its goal after {sc.n_steps} ticks at {RATE:g} Hz")
