"""The arm that yields (robot/execution.py impedance mode, robot/arm.py torque access) and pushes
(robot/push.py): the free arm holds its pose, a 40 N push moves it by centimetres on every arm
and it comes back, the stiffness is the one the gains say, and the rigid default is untouched."""

from __future__ import annotations

import numpy as np
import pytest

from hmmr_bullet.robot import Arm, RobotError, describe
from hmmr_bullet.robot.description import Impedance
from hmmr_bullet.robot.execution import execute_closed, execute_path, rotation_error
from hmmr_bullet.robot.push import Push, check_pushes

ARMS = ("baxter", "panda", "iiwa")
DT = 0.01  # s per path point


@pytest.fixture(scope="module", params=ARMS)
def arm(request):
    with Arm(describe(request.param)) as a:
        yield a


def _hold_here(arm, seconds: float, **kw):
    """The free arm: a path that stays on the home pose's tool point, ``seconds`` long."""
    arm.reset_home()
    x0 = arm.ee_position()
    return x0, execute_path(arm, np.repeat(x0[None], int(round(seconds / DT)) + 1, 0), DT, **kw)  # point 0 at 0 s


def test_the_jacobian_is_the_tool_points(arm):
    """``Arm.dynamics``' Jacobian against central differences of the tool point (PyBullet's
    Jacobian takes a point the docstring places at the centre of mass: the iiwa's flange is
    2 cm from its link's)."""
    arm.reset_home()
    q, qd, bias, mass, jac, x, quat = arm.dynamics()
    assert jac.shape == (6, arm.dof) and mass.shape == (arm.dof, arm.dof) and bias.shape == (arm.dof,)
    np.testing.assert_allclose(x, arm.ee_position(), atol=1e-9)
    fd = np.empty((3, arm.dof))
    for j in range(arm.dof):
        dq = np.zeros(arm.dof)
        dq[j] = 1e-4
        fd[:, j] = (arm.fk(q + dq) - arm.fk(q - dq)) / 2e-4
    # the tool point is read in single precision: 1e-3 of the largest entry is its noise here;
    # a Jacobian at the centre of mass is off by 2-25 % (the iiwa's columns)
    np.testing.assert_allclose(jac[:3], fd, atol=1e-3 * np.abs(fd).max())
    np.testing.assert_allclose(mass, mass.T, atol=1e-9)
    assert np.all(np.linalg.eigvalsh(mass) > 0)


def test_the_free_arm_holds_its_pose_without_a_push(arm):
    x0, res = _hold_here(arm, 1.0, mode="impedance")
    drift = np.linalg.norm(res.achieved - x0, axis=1)
    assert drift.max() < 1e-5  # gravity compensated to the model: no sag, no creep
    assert np.abs(res.qd).max() < 1e-3
    assert res.control == "impedance" and res.pushes == ()


@pytest.mark.parametrize("direction", [(1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, -1.0)])
def test_a_40_N_push_moves_the_free_arm_by_centimetres_and_it_returns(arm, direction):
    force = 40.0 * np.array(direction)
    x0, res = _hold_here(arm, 1.5, mode="impedance", pushes=[Push(0.2, force, 0.3)])
    d = res.achieved - x0
    peak = int(np.argmax(np.linalg.norm(d, axis=1)))
    # measured: 1.9-2.1 cm on Baxter, Panda and iiwa alike (2000 N/m: 2.0 cm at rest)
    assert 0.015 < np.linalg.norm(d[peak]) < 0.03, np.linalg.norm(d[peak])
    assert np.dot(d[peak], direction) > 0.95 * np.linalg.norm(d[peak])  # it yields along the push
    assert 0.2 <= peak * DT <= 0.55  # while pushed, or just after
    assert np.linalg.norm(d[-1]) < 1e-3  # and springs back within a second
    # the same push on the rigid default: nothing to see
    _, rigid = _hold_here(arm, 1.5, pushes=[Push(0.2, force, 0.3)])
    assert np.linalg.norm(rigid.achieved - x0, axis=1).max() < 1e-4 and rigid.control == "position"


def test_point_k_is_measured_at_k_dt_and_a_push_shows_after_it_starts():
    """Point 0 is the start, the arm at rest on it; point k is measured at k dt of simulated
    time: a push that starts at 0.2 s has not moved the arm at the point stamped 0.2 s, and has
    at the next one (the runs last (T - 1) dt: a push to their last instant is inside)."""
    with Arm(describe("panda")) as a:
        x0, res = _hold_here(a, 0.5, mode="impedance", pushes=[Push(0.2, (40.0, 0.0, 0.0), 0.3)])
    assert len(res.achieved) == 51 and np.array_equal(res.qd[0], np.zeros(a.dof))
    moved = np.linalg.norm(res.achieved - x0, axis=1)
    at = int(round(0.2 / DT))
    assert moved[:at + 1].max() < 1e-6 < 1e-5 < moved[at + 1], moved[at - 1:at + 3]


def test_the_stiffness_is_the_gains_at_rest(arm):
    """A long push: the arm settles where the Cartesian spring balances it, F / stiffness,
    the same on every arm (a joint-space spring would yield by the arm's geometry)."""
    x0, res = _hold_here(arm, 2.0, mode="impedance", pushes=[Push(0.1, (0.0, 30.0, 0.0), 1.9)])
    np.testing.assert_allclose(res.achieved[-1] - x0, [0.0, 30.0 / arm.impedance.stiffness, 0.0], atol=1.5e-3)


def test_zero_stiffness_is_the_compliant_arm_of_kinesthetic_teaching():
    soft = Impedance(stiffness=0.0, rotational_stiffness=20.0, null_stiffness=0.0)
    with Arm(describe("panda"), impedance=soft) as a:
        x0, still = _hold_here(a, 0.5, mode="impedance")
        assert np.linalg.norm(still.achieved - x0, axis=1).max() < 1e-4  # it floats where it is left
        _, pushed = _hold_here(a, 1.5, mode="impedance", pushes=[Push(0.2, (20.0, 0.0, 0.0), 0.3)])
        d = np.linalg.norm(pushed.achieved - x0, axis=1)
        assert d[-1] > 0.02 and d[-1] > 0.8 * d.max()  # moved, and stays where it was put


def test_an_impedance_run_leaves_the_rigid_default_as_it_was():
    """Position control before and after an impedance run on the same arm: the same numbers
    to the bit (the motors and PyBullet's joint damping are restored)."""
    with Arm(describe("baxter")) as a:
        a.reset_home()
        x0 = a.ee_position()
        path = x0 + np.linspace(0, 1, 40)[:, None] * np.array([0.0, 0.05, -0.05])
        first = execute_path(a, path, DT)
        a.reset_home()
        pushed = execute_path(a, path, DT, mode="impedance", pushes=[Push(0.1, (0, 0, 30), 0.1)])
        assert np.abs(pushed.achieved - first.achieved).max() > 1e-3
        a.reset_home()
        again = execute_path(a, path, DT)
        np.testing.assert_array_equal(again.achieved, first.achieved)
        np.testing.assert_array_equal(again.q, first.q)


def test_a_closed_loop_drives_the_compliant_arm_without_moving_it_by_ik():
    """IK in the loop does not touch the arm's state (it sets the joints at each iteration):
    at a steady 0.15 m/s the compliant arm keeps pace with its controller, tick by tick (reset
    onto each tick's IK answer first, it ran 1.5 times as fast)."""
    with Arm(describe("baxter")) as a:
        a.reset_home()
        x0 = a.ee_position() + np.array([0.0, -0.1, -0.1])
        v = np.array([0.0, 0.15, 0.0])
        res = execute_closed(a, lambda m: m + v * 0.04, x0, 40, 0.04)
        steps = np.diff(res.achieved[:, 1])[10:] / (v[1] * 0.04)
        np.testing.assert_allclose(steps, 1.0, atol=0.05)
        assert res.control == "impedance"


def test_pushes_are_bounded_and_refused_in_one_line():
    assert Push(0, (1, 2, 3), 0.5).force == (1.0, 2.0, 3.0)
    for bad, words in [(dict(at=-1.0), "push at"), (dict(at=float("nan")), "push at"),
                       (dict(force=(700.0, 800.0, 0.0)), "N is more than 1000 N"),
                       (dict(force=(1.0, 2.0)), "push force"), (dict(force=(1.0, "x", 0.0)), "push force"),
                       (dict(duration=0.0), "push duration"), (dict(duration=61.0), "push duration")]:
        kw = {"at": 1.0, "force": (0.0, 40.0, 0.0), "duration": 0.3, **bad}
        with pytest.raises(RobotError, match=words) as e:
            Push(**kw)
        assert "\n" not in str(e.value)
    push = Push(0.5, (0, 40, 0), 0.3)
    assert push.steps(240.0) == range(120, 192)  # 0.5 s <= i / 240 < 0.8 s
    with pytest.raises(RobotError, match=r"push #2 .* ends at 2\.3 s, after the run \(2 s long\)"):
        check_pushes([push, Push(2.0, (0, 0, 1), 0.3)], 2.0, 240.0)
    with pytest.raises(RobotError, match="acts on no physics step"):
        check_pushes([Push(0.501, (0, 0, 1), 0.001)], 2.0, 240.0)
    with pytest.raises(RobotError, match="at most 100"):
        check_pushes([push] * 101, 2.0, 240.0)


def test_a_run_refuses_a_bad_mode_a_late_push_and_a_push_on_a_kinematic_arm(arm):
    x = arm.ee_position()
    path = np.repeat(x[None], 10, 0)
    with pytest.raises(RobotError, match="mode: expected one of position, impedance"):
        execute_path(arm, path, DT, mode="torque")
    with pytest.raises(RobotError, match="after the run"):
        execute_path(arm, path, DT, mode="impedance", pushes=[Push(0.05, (1, 0, 0), 0.1)])
    with Arm(describe("iiwa"), kinematic=True) as kin:
        with pytest.raises(RobotError, match="pushes need physics"):
            execute_closed(kin, lambda m: m, kin.ee_position(), 5, DT, pushes=[Push(0.0, (1, 0, 0), 0.01)])


def test_rotation_error_turns_one_orientation_into_the_other():
    from scipy.spatial.transform import Rotation

    rng = np.random.default_rng(3)
    for _ in range(20):
        a, b = Rotation.random(random_state=rng), Rotation.random(random_state=rng)
        err = np.array(rotation_error(b.as_quat(), a.as_quat()))
        assert np.linalg.norm(err) <= np.pi + 1e-9
        np.testing.assert_allclose((Rotation.from_rotvec(err) * a).as_matrix(), b.as_matrix(), atol=1e-9)
    assert rotation_error((0, 0, 0, 1), (0, 0, 0, -1)) == (0.0, 0.0, 0.0)  # q and -q: no turn


def _law_in_numpy(q, qd, bias, mass, jac, x, quat, targets, gains, friction, limit, damping, h):
    """:class:`ImpedanceLaw`'s formula, written out in numpy (the reference of the compiled law)."""
    dof = len(q)
    xt, vt, at, orient = targets[:3], targets[3:6], targets[6:9], targets[9:13]
    qt, qdt = targets[13:13 + dof], targets[13 + dof:]
    k, d, kn, dn = gains[:6], gains[6:12], gains[12], gains[13]
    e = np.concatenate([xt - x, rotation_error(orient, quat)])
    v, a = np.concatenate([vt, np.zeros(3)]), np.concatenate([at, np.zeros(3)])
    pinv_t = np.linalg.solve(jac @ jac.T + damping * np.eye(6), jac)
    null = np.eye(dof) - jac.T @ pinv_t
    spring = jac.T @ (k * e) + null @ (kn * (qt - q))
    reference = jac.T @ (d * v) + null @ (dn * qdt) + mass @ (pinv_t.T @ a)
    big_b = jac.T @ np.diag(d) @ jac + dn * null + np.diag(friction)
    qd_next = np.linalg.solve(mass + h * big_b, mass @ qd + h * reference)
    return np.clip(bias + spring + reference - big_b @ qd_next, -limit, limit)


def test_the_compiled_law_is_the_documented_formula(arm):
    """``robot.law.torques`` against the formula of ``ImpedanceLaw`` in numpy, on the arm's own
    model at random states and targets (the torque limit active on some)."""
    from hmmr_bullet.robot import law
    from hmmr_bullet.robot.execution import ImpedanceLaw

    rng = np.random.default_rng(3)
    arm.reset_home()
    impedance = ImpedanceLaw(arm)
    for trial in range(5):
        q0 = arm.arm_state()[0] + rng.normal(scale=0.2, size=arm.dof)
        arm.set_arm(q0, rng.normal(scale=0.5, size=arm.dof))
        q, qd, bias, mass, jac, x, quat = arm.dynamics()
        targets = np.concatenate([x + rng.normal(scale=0.05, size=3), rng.normal(size=3), rng.normal(size=3),
                                  impedance.orientation, q0 + rng.normal(scale=0.1, size=arm.dof),
                                  rng.normal(size=arm.dof)])
        args = (q, qd, bias, mass, jac, x, np.asarray(quat, float), targets, impedance.gains, impedance.friction,
                impedance.limit, 1e-6, impedance.h)
        got, want = law.torques(*args), _law_in_numpy(*args)
        np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-9 * np.abs(want).max())
        np.testing.assert_allclose(got, impedance.torques(arm, *np.split(targets[:9], 3), targets[13:13 + arm.dof],
                                                          targets[13 + arm.dof:]), rtol=0, atol=0)
    arm.reset_home()
