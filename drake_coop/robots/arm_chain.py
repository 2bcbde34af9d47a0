"""An arm's kinematics and dynamics for the control tick: compiled recursions over its chain.

:class:`~drake_coop.robots.arm_model.ArmModel` answers every question about an arm with Drake's
``MultibodyPlant``. A control tick asks five of them per arm (the tool pose, J_i, J̇_i q̇_i,
M_i q̈_i + C_i q̇_i and g_i), and each answer costs a call into Drake from Python and a refresh of
the arm context's caches: about 50 µs per arm and tick, more than the laws themselves (measured
on the motion controller, ``benchmarks/plant_benchmark.py``). :class:`ArmChain` holds the same
arm as arrays read from that plant (each revolute joint's frames and axis, each link's mass, centre
of mass and inertia, as the model's context has them, link-mass errors included), and two
kernels answer the five questions in two passes over the chain:

* :func:`chain_kinematics`: the tool pose X_WE, J_i in Drake's order [ω; v] and the bias
  acceleration J̇_i q̇_i in Drake's order [α; a] (the tool origin's, measured and expressed in
  world), by the forward recursion over the joint origins o_k (each fixed in both links of joint
  k):  ω_k = ω_{k−1} + a_k q̇_k,  α_k = α_{k−1} + ω_{k−1} × a_k q̇_k + a_k q̈_k,
  a_{o_{k+1}} = a_{o_k} + α_k × r_k + ω_k × (ω_k × r_k),  r_k = o_{k+1} − o_k;
* :func:`chain_tool_pose`: X_WE alone (the internal wrench estimator's R_i);
* :func:`chain_inverse_dynamics`: τ = M_i(q) q̈ + C_i(q, q̇) q̇ + g_i(q), the recursive
  Newton–Euler algorithm in world coordinates with gravity as an upward acceleration of the base;
* :func:`chain_mass_matrix`: M_i(q), column k the Newton–Euler torque of a unit q̈_k at rest,
  less gravity's (for the redundant arm's generalized inverse).

They are Drake's numbers to round-off (``tests/robots/test_arm_chain.py`` compares them with
:class:`ArmModel` at random states to 1e-12), for a chain of revolute joints only, which is
what :class:`ArmChain` accepts.
"""

import numpy as np
from pydrake.multibody.tree import RevoluteJoint

from drake_coop.math.jit import kernel


class ArmChain:
    """The arrays of an arm's serial chain of revolute joints, from ``model``'s plant.

    For joint k (in order from the base): ``R_PF[k]``, ``p_PF[k]`` its frame F on the parent
    link, ``R_MB[k]``, ``p_MB[k]`` the child link's frame in its frame M, ``axis[k]`` (in F),
    and the child link's ``mass[k]``, centre of mass ``com[k]`` and rotational inertia about it
    ``inertia[k]`` (link frame); ``R_base``, ``p_base``: the first parent link's pose in world;
    ``R_tool``, ``p_tool``: the tool frame in the last link. ``order[k]`` is joint k's index in
    q. Raises ValueError if the arm is not such a chain.
    """

    def __init__(self, model, context):
        """``model``: the :class:`~drake_coop.robots.arm_model.ArmModel`; ``context``: a context of
        its plant holding its parameters (use :attr:`ArmModel.chain`)."""
        plant = model.plant
        joints = [plant.get_joint(index) for index in plant.GetJointIndices()
                  if plant.get_joint(index).num_velocities() > 0]
        n = len(joints)
        if n != model.num_joints or any(not isinstance(j, RevoluteJoint) for j in joints):
            raise ValueError("ArmChain: the arm must be a chain of revolute joints only")
        # Bodies welded together move as one link: each is known by its weld group's first
        # body, and a link's mass, centre of mass and inertia are its group's.
        group = {}
        for index in plant.GetBodyIndices(model.instance):
            welded = [body.index() for body in plant.GetBodiesWeldedTo(plant.get_body(index))]
            group[index] = min(welded)
        by_parent = {group[joint.parent_body().index()]: joint for joint in joints}
        tool_body = model.tool_frame.body()
        base = next(j for j in joints if group[j.parent_body().index()]
                    not in {group[k.child_body().index()] for k in joints}).parent_body()
        chain, body = [], base
        while group[body.index()] in by_parent:
            joint = by_parent[group[body.index()]]
            chain.append(joint)
            body = joint.child_body()
        if len(chain) != n or group[body.index()] != group[tool_body.index()]:
            raise ValueError("ArmChain: the joints must form one serial chain ending at the tool")
        X_WBase = base.body_frame().CalcPoseInWorld(context)
        self.R_base, self.p_base = X_WBase.rotation().matrix().copy(), X_WBase.translation()
        self.R_PF, self.p_PF = np.empty((n, 3, 3)), np.empty((n, 3))
        self.R_MB, self.p_MB = np.empty((n, 3, 3)), np.empty((n, 3))
        self.axis, self.mass = np.empty((n, 3)), np.empty(n)
        self.com, self.inertia = np.empty((n, 3)), np.empty((n, 3, 3))
        self.order = np.empty(n, dtype=np.int64)
        parent = base
        for k, joint in enumerate(chain):
            X_PF = _pose_on(joint.frame_on_parent(), parent, context)
            X_MB = joint.frame_on_child().GetFixedPoseInBodyFrame().inverse()
            self.R_PF[k], self.p_PF[k] = X_PF.rotation().matrix(), X_PF.translation()
            self.R_MB[k], self.p_MB[k] = X_MB.rotation().matrix(), X_MB.translation()
            self.axis[k] = joint.revolute_axis()
            child = joint.child_body()
            welded = [b.index() for b in plant.GetBodiesWeldedTo(child)]
            spatial = (child.CalcSpatialInertiaInBodyFrame(context) if len(welded) == 1 else
                       plant.CalcSpatialInertia(context, child.body_frame(), welded))
            mass, com = spatial.get_mass(), spatial.get_com()
            about_origin = spatial.CalcRotationalInertia().CopyToFullMatrix3()
            self.mass[k], self.com[k] = mass, com
            self.inertia[k] = about_origin - mass * (com @ com * np.eye(3) - np.outer(com, com))
            self.order[k] = joint.velocity_start()
            parent = child
        X_BE = _pose_on(model.tool_frame, parent, context)
        self.R_tool, self.p_tool = X_BE.rotation().matrix().copy(), X_BE.translation()
        self.gravity = plant.gravity_field().gravity_vector().copy()
        if not np.array_equal(self.order, np.arange(n)):
            raise ValueError("ArmChain: the joints' velocities must be in chain order")
        # Packed for the kernels (a compiled call's overhead grows with its argument count):
        # one row of LINK_SIZE per link, and the base, tool and gravity in one vector.
        self.links = np.hstack([self.R_PF.reshape(n, 9), self.p_PF, self.R_MB.reshape(n, 9),
                                self.p_MB, self.axis, self.mass[:, None], self.com,
                                self.inertia.reshape(n, 9)])
        self.ends = np.concatenate([self.R_base.ravel(), self.p_base, self.R_tool.ravel(),
                                    self.p_tool, self.gravity])

    def kinematics(self, q, qdot, X, J, bias) -> None:
        """X_WE (3 x 4) into ``X``, J_i [ω; v] (6 x n) into ``J``, J̇_i q̇_i [α; a] into
        ``bias``."""
        chain_kinematics(self.links, self.ends, q, qdot, X, J, bias)

    def tool_pose(self, q, X) -> None:
        """X_WE (3 x 4, [R_i | x_it]) into ``X``: the forward kinematics alone."""
        chain_tool_pose(self.links, self.ends, q, X)

    def inverse_dynamics(self, q, qdot, qddot, torque) -> None:
        """M_i q̈ + C_i q̇ + g_i into ``torque``."""
        chain_inverse_dynamics(self.links, self.ends, q, qdot, qddot, torque)

    def mass_matrix(self, q, M) -> None:
        """M_i(q) (n x n) into ``M``."""
        chain_mass_matrix(self.links, self.ends, q, M)


def _pose_on(frame, body, context):
    """``frame``'s pose in ``body``'s frame: its fixed pose if it is on ``body``, else through
    the welds between them."""
    if frame.body().index() == body.index():
        return frame.GetFixedPoseInBodyFrame()
    return frame.CalcPose(context, body.body_frame())


#: Columns of a row of :attr:`ArmChain.links`: R_PF (row-major), p_PF, R_MB, p_MB, the axis,
#: the mass, the centre of mass, the inertia about it (row-major).
R_PF, P_PF, R_MB, P_MB, AXIS, MASS, COM, INERTIA = 0, 9, 12, 21, 24, 27, 28, 31
LINK_SIZE = 40
#: Entries of :attr:`ArmChain.ends`: R_base, p_base, R_tool, p_tool, gravity.
R_BASE, P_BASE, R_TOOL, P_TOOL, GRAVITY = 0, 9, 12, 21, 24


@kernel
def _rotation_about(axis, angle, out):
    """out = Rot(axis, angle) (Rodrigues; ``axis`` a unit vector)."""
    c, s = np.cos(angle), np.sin(angle)
    x, y, z = axis[0], axis[1], axis[2]
    t = 1.0 - c
    out[0, 0] = c + x * x * t
    out[0, 1] = x * y * t - z * s
    out[0, 2] = x * z * t + y * s
    out[1, 0] = y * x * t + z * s
    out[1, 1] = c + y * y * t
    out[1, 2] = y * z * t - x * s
    out[2, 0] = z * x * t - y * s
    out[2, 1] = z * y * t + x * s
    out[2, 2] = c + z * z * t


@kernel
def _product(A, B, out):
    """out = A B for 3 x 3 A, B (no BLAS: numba's matmul needs SciPy, and these are 3 x 3)."""
    for i in range(3):
        for j in range(3):
            out[i, j] = A[i, 0] * B[0, j] + A[i, 1] * B[1, j] + A[i, 2] * B[2, j]


@kernel
def _matrix(vector, start):
    """The 3 x 3 matrix stored row-major in vector[start:start + 9] (a view)."""
    return vector[start:start + 9].reshape(3, 3)


@kernel
def _rotate_into(R, v, out):
    """out = R v (3 x 3 R, 3-vectors; no allocation)."""
    for i in range(3):
        out[i] = R[i, 0] * v[0] + R[i, 1] * v[1] + R[i, 2] * v[2]


@kernel
def _forward_positions(links, ends, q, R, o, a, origins):
    """Each link's rotation R[k] and origin origins[k], each joint's origin o[k] and axis a[k]
    in world (in place: the tick's kernels allocate only their scratch)."""
    n = links.shape[0]
    R_F = np.empty((3, 3))
    R_M = np.empty((3, 3))
    turn = np.empty((3, 3))
    offset = np.empty(3)
    R_parent = _matrix(ends, R_BASE)
    p_parent = ends[P_BASE:P_BASE + 3]
    for k in range(n):
        link = links[k]
        _product(R_parent, _matrix(link, R_PF), R_F)
        _rotate_into(R_parent, link[P_PF:P_PF + 3], offset)
        for i in range(3):
            o[k, i] = p_parent[i] + offset[i]
        axis = link[AXIS:AXIS + 3]
        _rotate_into(R_F, axis, a[k])
        _rotation_about(axis, q[k], turn)
        _product(R_F, turn, R_M)
        _product(R_M, _matrix(link, R_MB), R[k])
        _rotate_into(R_M, link[P_MB:P_MB + 3], offset)
        for i in range(3):
            origins[k, i] = o[k, i] + offset[i]
        R_parent = R[k]
        p_parent = origins[k]


@kernel
def _cross_add(a, b, scale, out):
    """out += scale · (a × b) (3-vectors; no allocation)."""
    out[0] += scale * (a[1] * b[2] - a[2] * b[1])
    out[1] += scale * (a[2] * b[0] - a[0] * b[2])
    out[2] += scale * (a[0] * b[1] - a[1] * b[0])


@kernel
def _cross_into(a, b, out):
    """out = a × b (3-vectors; no allocation)."""
    out[0] = a[1] * b[2] - a[2] * b[1]
    out[1] = a[2] * b[0] - a[0] * b[2]
    out[2] = a[0] * b[1] - a[1] * b[0]


@kernel
def _advance_point(acceleration, alpha, omega, r, scratch):
    """acceleration += α × r + ω × (ω × r): from a point of a link to another, r apart."""
    _cross_add(alpha, r, 1.0, acceleration)
    _cross_into(omega, r, scratch)
    _cross_add(omega, scratch, 1.0, acceleration)


@kernel
def chain_kinematics(links, ends, q, qdot, X, J, bias):
    """The tool pose, J_i and J̇_i q̇_i (see the module docstring; Drake's orders)."""
    n = links.shape[0]
    R = np.empty((n, 3, 3))
    o = np.empty((n + 1, 3))
    a = np.empty((n, 3))
    origins = np.empty((n, 3))
    _tool_pose_into(links, ends, q, R, o, a, origins, X)
    omega = np.zeros(3)
    alpha = np.zeros(3)
    acceleration = np.zeros(3)  # of the joint origin o[k + 1], q̈ = 0
    r = np.empty(3)
    scratch = np.empty(3)
    for k in range(n):
        for i in range(3):
            J[i, k] = a[k, i]
            r[i] = o[n, i] - o[k, i]
        _cross_into(a[k], r, J[3:6, k])
        _cross_add(omega, a[k], qdot[k], alpha)  # α += ω_{k−1} × a_k q̇_k
        for i in range(3):
            omega[i] += a[k, i] * qdot[k]
            r[i] = o[k + 1, i] - o[k, i]
        _advance_point(acceleration, alpha, omega, r, scratch)
    bias[0:3] = alpha
    bias[3:6] = acceleration


@kernel
def _tool_pose_into(links, ends, q, R, o, a, origins, X):
    """The forward pass (:func:`_forward_positions`), then the tool pose X_WE into ``X`` and the
    tool origin into o[n]."""
    n = links.shape[0]
    _forward_positions(links, ends, q, R, o, a, origins)
    _product(R[n - 1], _matrix(ends, R_TOOL), X[:, :3])
    _rotate_into(R[n - 1], ends[P_TOOL:P_TOOL + 3], o[n])
    for i in range(3):
        o[n, i] += origins[n - 1, i]
        X[i, 3] = o[n, i]


@kernel
def chain_tool_pose(links, ends, q, X):
    """The tool pose X_WE into ``X`` (3 x 4)."""
    n = links.shape[0]
    _tool_pose_into(links, ends, q, np.empty((n, 3, 3)), np.empty((n + 1, 3)),
                    np.empty((n, 3)), np.empty((n, 3)), X)


@kernel
def chain_inverse_dynamics(links, ends, q, qdot, qddot, torque):
    """τ = M q̈ + C q̇ + g by recursive Newton–Euler (see the module docstring)."""
    n = links.shape[0]
    R = np.empty((n, 3, 3))
    o = np.empty((n + 1, 3))
    a = np.empty((n, 3))
    origins = np.empty((n, 3))
    _forward_positions(links, ends, q, R, o, a, origins)
    arms = np.empty((n, 3))     # c_k − o_k: from the joint origin to the link's centre of mass
    forces = np.empty((n, 3))   # m_k a_ck
    moments = np.empty((n, 3))  # I_k α_k + ω_k × I_k ω_k (about the centre of mass)
    omega = np.zeros(3)
    alpha = np.zeros(3)
    acceleration = -ends[GRAVITY:GRAVITY + 3]  # of joint origin o[k]: gravity as base accel.
    r = np.empty(3)
    scratch = np.empty(3)
    body = np.empty(3)
    for k in range(n):
        link = links[k]
        if k > 0:
            for i in range(3):
                r[i] = o[k, i] - o[k - 1, i]
            _advance_point(acceleration, alpha, omega, r, scratch)
        _cross_add(omega, a[k], qdot[k], alpha)
        for i in range(3):
            alpha[i] += a[k, i] * qddot[k]
            omega[i] += a[k, i] * qdot[k]
        _rotate_into(R[k], link[COM:COM + 3], r)
        for i in range(3):
            arms[k, i] = origins[k, i] + r[i] - o[k, i]
        a_c = acceleration.copy()
        _advance_point(a_c, alpha, omega, arms[k], scratch)
        for i in range(3):
            forces[k, i] = link[MASS] * a_c[i]
        # I ω and I α in world: R I_B Rᵀ v
        inertia = _matrix(link, INERTIA)
        for i in range(3):
            scratch[i] = R[k, 0, i] * omega[0] + R[k, 1, i] * omega[1] + R[k, 2, i] * omega[2]
        _rotate_into(inertia, scratch, body)
        _rotate_into(R[k], body, scratch)  # I ω
        _cross_into(omega, scratch, moments[k])
        for i in range(3):
            scratch[i] = R[k, 0, i] * alpha[0] + R[k, 1, i] * alpha[1] + R[k, 2, i] * alpha[2]
        _rotate_into(inertia, scratch, body)
        _rotate_into(R[k], body, scratch)  # I α
        for i in range(3):
            moments[k, i] += scratch[i]
    f = np.zeros(3)
    m = np.zeros(3)  # about o[k + 1], then shifted to o[k]
    for k in range(n - 1, -1, -1):
        if k < n - 1:
            for i in range(3):
                r[i] = o[k + 1, i] - o[k, i]
            _cross_add(r, f, 1.0, m)
        _cross_add(arms[k], forces[k], 1.0, m)
        for i in range(3):
            m[i] += moments[k, i]
            f[i] += forces[k, i]
        torque[k] = a[k, 0] * m[0] + a[k, 1] * m[1] + a[k, 2] * m[2]


@kernel
def chain_mass_matrix(links, ends, q, M):
    """M_i(q) into ``M`` (n x n): column k is τ(q, 0, e_k) − τ(q, 0, 0)."""
    n = links.shape[0]
    rest = np.zeros(n)
    unit = np.zeros(n)
    gravity = np.empty(n)
    column = np.empty(n)
    chain_inverse_dynamics(links, ends, q, rest, rest, gravity)
    for k in range(n):
        unit[k] = 1.0
        chain_inverse_dynamics(links, ends, q, rest, unit, column)
        unit[k] = 0.0
        for j in range(n):
            M[j, k] = column[j] - gravity[j]
