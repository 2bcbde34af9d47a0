"""Stability of the sampled closed loop: the Floquet multipliers of one control period.

The cascade runs at a fixed rate while the plant evolves in continuous time, so the closed loop is
a sampled-data system. At a hold (constant commands) the map that takes the whole diagram state —
the plant's continuous state and every controller's discrete state — from one control tick to the
next has a fixed point; the eigenvalues μ of its Jacobian are the closed-loop multipliers, and
the loop is locally asymptotically stable exactly when every |μ| < 1 (continuous-time
eigenvalues λ relate by μ = exp(λ T)).

:func:`closed_loop_multipliers` computes that Jacobian by finite differences of Drake's own
simulation over one period (one period per state coordinate), so it covers everything in the
diagram: the Python stages, the sensors, the integrator.

The state lives on a manifold, and the Jacobian is taken on it. The ball's unit quaternion (4
numbers, 3 degrees of freedom) and each impedance stage's rotation matrix (9 numbers, 3 degrees of
freedom; a stage names them by ``rotation_states()``) are perturbed along SO(3), x ⊕ δθ, and the
period's change is read back as a rotation vector (:func:`_charts`). Their redundant directions, off
SO(3), are not differenced: each would add a multiplier of 1 that carries no dynamics, a Jordan
block of them per stage, and with the sensors loaded (a squeeze held in them) the finite
differences' round-off would couple those blocks with the dynamics and split them into rings of |μ|
= 1 + 3e-8 about 1 (|μ − 1| = 2.5e-6), a false "marginal" radius. On the manifold the paper's
scenario has 98 coordinates instead of 117, and the multipliers that carry dynamics are the same.
States that persist unchanged (a saturation clock) still give multipliers of exactly 1;
:func:`spectral_radius` leaves those out.

How one period is taken. Under the fixed-step semi-explicit Euler every cell runs with, a period
is the diagram's periodic discrete update at its start followed by m integration steps with the
updated (held) discrete state, and :func:`closed_loop_multipliers` takes exactly those steps
itself (:func:`_advance_one_period`: Drake's ``EvalUniquePeriodicDiscreteUpdate``, then m times
v ← v + h v̇, q ← q + h N(q) v, as ``SemiExplicitEulerIntegrator`` does), with no ``Simulator``:
a ``Simulator.Initialize`` per state component cost more than the period itself (1.2 ms against
1 ms, measured). Any other integrator, a diagram whose periodic updates differ in period or
offset, or one without continuous plants (the discrete cell, whose torque holders tick as
unrestricted updates before the plant's step, :mod:`drake_coop.systems.ticks`, which only a
``Simulator`` orders) goes through a ``Simulator``; ``tests/stability/test_multipliers.py``
checks that both give the same multipliers. Which integrator a period is differenced with,
and at what step: :func:`checked_integration` (an error-controlled scheme's steps are no smooth
map of the state).
"""

import hashlib

import numpy as np
from pydrake.multibody.plant import MultibodyPlant
from pydrake.systems.analysis import (
    ApplySimulatorConfig,
    InitializeParams,
    Simulator,
    SimulatorConfig,
)
from pydrake.systems.framework import Context, Diagram

from drake_coop.diagrams.integration import EXPLICIT_SCHEMES, grasp_simulator_config

#: Multipliers this close to exactly 1 are taken for redundant coordinates.
REDUNDANT_TOLERANCE = 1e-6


def _state_vector(context: Context) -> np.ndarray:
    parts = [context.get_continuous_state_vector().CopyToVector()]
    discrete = context.get_discrete_state()
    for group in range(discrete.num_groups()):
        parts.append(discrete.get_vector(group).CopyToVector())
    return np.concatenate(parts)


def _set_state_vector(context: Context, x: np.ndarray) -> None:
    n = context.num_continuous_states()
    context.SetContinuousState(x[:n])
    discrete = context.get_mutable_discrete_state()
    offset = n
    for group in range(discrete.num_groups()):
        size = discrete.get_vector(group).size()
        discrete.get_mutable_vector(group).SetFromVector(x[offset:offset + size])
        offset += size


def _set_changed_state(context: Context, x: np.ndarray, reference: np.ndarray) -> None:
    """:func:`_set_state_vector`, but only the blocks (the continuous state, each discrete
    group) where ``x`` differs from ``reference``, the state ``context`` holds."""
    n = context.num_continuous_states()
    if not np.array_equal(x[:n], reference[:n]):
        context.SetContinuousState(x[:n])
    discrete = context.get_mutable_discrete_state()
    offset = n
    for group in range(discrete.num_groups()):
        size = discrete.get_vector(group).size()
        block = x[offset:offset + size]
        if not np.array_equal(block, reference[offset:offset + size]):
            discrete.get_mutable_vector(group).SetFromVector(block)
        offset += size


#: The relative finite-difference step of a period's map under a fixed-step explicit scheme.
RELATIVE_STEP = 1e-7
#: The same under a fixed-step implicit scheme: its Newton iterates hold a step's result near,
#: not at, the root, and steps of 1e-7 difference that residue (implicit Euler at 1 ms on the
#: paper's start: ρ 1.61 at 1e-7, 1.06 at 1e-6, 0.99122 at 1e-5; the explicit loop's 0.99095).
IMPLICIT_RELATIVE_STEP = 1e-5


def checked_integration(diagram: Diagram, context: Context, period: float,
                        simulator_config: SimulatorConfig) -> tuple[SimulatorConfig, float]:
    """The integrator a period's map is differenced with, and its relative step.

    A fixed-step scheme is the run's own: explicit with :data:`RELATIVE_STEP`, implicit with
    :data:`IMPLICIT_RELATIVE_STEP`. An error-controlled scheme chooses its steps from its error
    estimate, so its period is no smooth map of the state (implicit Euler at accuracy 1e-3 gave
    ρ 3.31 at the paper's start); it approximates the continuous plant, whose sampled loop is
    differenced through the cell's fixed explicit step
    (:func:`~drake_coop.diagrams.integration.grasp_simulator_config`; at accuracy 1e-8 implicit
    Euler, Radau3 and velocity-implicit Euler give ρ 0.99095-0.99106 there, the explicit step
    0.99095).
    """
    if simulator_config.use_error_control:
        return grasp_simulator_config(diagram, period, context=context), RELATIVE_STEP
    if simulator_config.integration_scheme not in EXPLICIT_SCHEMES:
        return simulator_config, IMPLICIT_RELATIVE_STEP
    return simulator_config, RELATIVE_STEP


def closed_loop_multipliers(diagram: Diagram, context: Context, period: float,
                            simulator_config: SimulatorConfig,
                            relative_step: float | None = None) -> np.ndarray:
    """Eigenvalues of the one-period map of ``diagram`` at ``context`` (a control tick).

    ``context`` must hold the state just before a tick's discrete update (as a Simulator leaves
    it after ``AdvanceTo`` a tick time). Costs one simulated period per coordinate of the state
    on its manifold (:func:`period_jacobian`): 98 for the paper's diagram.
    """
    return np.linalg.eigvals(period_jacobian(diagram, context, period, simulator_config,
                                             relative_step))


def period_jacobian(diagram: Diagram, context: Context, period: float,
                    simulator_config: SimulatorConfig,
                    relative_step: float | None = None) -> np.ndarray:
    """The Jacobian of the one-period map at ``context``, in the manifold coordinates of
    :func:`_charts` (rotations as rotation vectors, every other coordinate as it is), taken
    with :func:`checked_integration` (``relative_step``, if given, replaces its step); see
    :func:`closed_loop_multipliers`."""
    return PeriodMap(diagram, context, period, simulator_config, relative_step).jacobian()


class PeriodMap:
    """The one-period map of ``diagram`` from ``context`` (a control tick), ready to be
    differenced: the integration and relative step of :func:`checked_integration`, the state
    ``x0`` and its image ``f0``, the tangent directions and their finite-difference steps.
    :meth:`jacobian` differences it one column per direction; :meth:`fingerprint` identifies
    the map for :class:`RadiusMemo`."""

    def __init__(self, diagram: Diagram, context: Context, period: float,
                 simulator_config: SimulatorConfig, relative_step: float | None = None):
        self.diagram, self.context = diagram, context
        self.simulator_config, chosen_step = checked_integration(diagram, context, period,
                                                                 simulator_config)
        self.relative_step = chosen_step if relative_step is None else relative_step
        self.x0 = _state_vector(context)
        self._charts = rotations, quaternions = _charts(diagram, context)
        self.advance = _period_map(diagram, context, period, self.simulator_config)
        self.f0 = self.advance(self.x0)
        self.tangent, self.read_back, scales = _tangent_space(self.x0, self.f0, rotations,
                                                              quaternions)
        self.steps = self.relative_step * scales
        #: the state coordinate of each plain tangent direction (the first ones), in order
        self.plain = _plain_coordinates(self.x0.size, rotations, quaternions)

    def jacobian(self) -> np.ndarray:
        """The map's Jacobian in the tangent coordinates, one period per direction but those
        of :meth:`overwritten_columns`, which are zero."""
        size = self.steps.size
        jacobian = np.zeros((size, size))
        skipped = self.overwritten_columns()
        for j, step in enumerate(self.steps):
            if j not in skipped:
                jacobian[:, j] = self.read_back @ (
                    self.advance(self.x0 + step * self.tangent[:, j]) - self.f0) / step
        return jacobian

    def overwritten_columns(self) -> set[int]:
        """The tangent directions of the discrete state groups that the tick's discrete update
        overwrites without reading (a drive's held torque): each group's plain coordinates
        displaced by their steps at once leave the update's result as it is, bit for bit, so
        the period from any of them is the period from ``x0`` and their columns are zero. Found
        by one discrete update per group; none where the period is taken by a ``Simulator``
        (:func:`_period_map`)."""
        if not getattr(self.advance, "direct", False):
            return set()
        work = self.context.Clone()
        reference = _discrete_vector(self.diagram.EvalUniquePeriodicDiscreteUpdate(work))
        skipped: set[int] = set()
        for columns in self._plain_columns_by_group():
            x = self.x0.copy()
            x[self.plain[columns]] += self.steps[columns]
            _set_state_vector(work, x)
            update = _discrete_vector(self.diagram.EvalUniquePeriodicDiscreteUpdate(work))
            if np.array_equal(update, reference):
                skipped.update(int(j) for j in columns)
        return skipped

    def _plain_columns_by_group(self):
        """The tangent columns of the plain coordinates of each discrete state group."""
        offset = self.context.num_continuous_states()
        discrete = self.context.get_discrete_state()
        for group in range(discrete.num_groups()):
            end = offset + discrete.get_vector(group).size()
            columns = np.flatnonzero((self.plain >= offset) & (self.plain < end))
            if columns.size:
                yield columns
            offset = end

    def coordinate_names(self) -> list[str]:
        """The name of each tangent direction, the Jacobian's rows and columns in order: a
        plant's coordinate by Drake's state name (``arm1::arm_wrist_pitch_q``), a system's
        discrete state by the system's name and the entry's, where the system names them (its
        ``state_names()``: ``arm1_internal_impedance.ω_y``, ``arm1_motion_controller.τ_5``),
        else as ``system[group][index]`` (the continuous state as group ``c``), a rotation as
        the turn about an axis of the rotated frame (``ball turn y``,
        ``external_impedance.R turn x``)."""
        names, bodies = _coordinate_names(self.diagram, self.context)
        rotations, quaternions = self._charts
        turned = [names[block[0]].removesuffix("_xx") for block in rotations]
        turned += [bodies[int(block[0])] for block in quaternions]
        return [names[i] for i in self.plain] + [f"{name} turn {axis}" for name in turned
                                                 for axis in "xyz"]

    def fingerprint(self) -> str:
        """A SHA-256 digest of what the map is at this diagram: the integration and its
        relative step, the time, the state ``x0``, every numeric parameter of every system
        except a stateless source's (a system without inputs or state: what it gives the loop
        is in its outputs, which the ticks below see), and the period's result from ``x0`` and
        from ``x0 ± d``, d every tangent direction's step at once with a fixed sign pattern.
        What the key holds only through those three periods — the abstract parameters (the
        contact material of a SceneGraph), a stateless source's parameters (the commanded
        forces) — enters the Jacobian only where it changes them: out of contact the contact
        force is zero whatever the material, and a command that is zero over the period (a
        force on a ramp not yet started) gives the same period whatever its size."""
        digest = hashlib.sha256()
        config = self.simulator_config
        digest.update(repr((config.integration_scheme, config.max_step_size, config.accuracy,
                            config.use_error_control, self.relative_step,
                            self.context.get_time())).encode())
        digest.update(self.x0.tobytes())
        for values in _keyed_parameters(self.diagram, self.context):
            digest.update(values.tobytes())
        signs = np.random.default_rng(0).choice((-1.0, 1.0), self.steps.size)
        displacement = self.tangent @ (signs * self.steps)
        for x in (self.x0 + displacement, self.x0 - displacement):
            digest.update(self.advance(x).tobytes())
        digest.update(self.f0.tobytes())
        return digest.hexdigest()


def _keyed_parameters(diagram: Diagram, context: Context):
    """The numeric parameters of every leaf system of ``diagram`` at ``context`` that has an
    input port or state (not a stateless source), each group's values, system by system."""
    for system in _leaf_systems(diagram):
        local = system.GetMyContextFromRoot(context)
        if system.num_input_ports() == 0 and local.num_total_states() == 0:
            continue
        for group in range(local.num_numeric_parameter_groups()):
            yield np.asarray(local.get_numeric_parameter(group).get_value(), dtype=float)


class RadiusMemo:
    """Spectral radii of one-period maps already differenced, by their
    :meth:`PeriodMap.fingerprint`, the ``size`` most recent; kept with one built diagram
    (the fingerprint says nothing of the diagram's structure). ``served`` and ``computed``
    count what :func:`memo_radius` did."""

    def __init__(self, size: int = 256):
        self.size = size
        self._radii: dict[str, float] = {}
        self.served = self.computed = 0

    def get(self, key: str) -> float | None:
        return self._radii.get(key)

    def put(self, key: str, radius: float) -> None:
        self._radii[key] = radius
        while len(self._radii) > self.size:
            del self._radii[next(iter(self._radii))]


def memo_radius(diagram: Diagram, context: Context, period: float,
                simulator_config: SimulatorConfig, memo: RadiusMemo) -> tuple[float, bool]:
    """(ρ of the one-period map at ``context``, whether ``memo`` served it): the radius kept
    for the map's fingerprint (three periods), else the map differenced
    (:meth:`PeriodMap.jacobian`) and its radius kept."""
    period_map = PeriodMap(diagram, context, period, simulator_config)
    key = period_map.fingerprint()
    radius = memo.get(key)
    if radius is not None:
        memo.served += 1
        return radius, True
    radius = spectral_radius(np.linalg.eigvals(period_map.jacobian()))
    memo.put(key, radius)
    memo.computed += 1
    return radius, False


def _charts(diagram: Diagram, context: Context) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """Where :func:`_state_vector` holds rotations: the indices of every row-major rotation
    matrix (9 each, from the systems' ``rotation_states()``: (discrete state group, first
    entry) pairs) and of every floating body's quaternion (4 each, w x y z, of every
    MultibodyPlant). Found by writing each coordinate's own index into a copy of ``context`` and
    reading the systems' states back (:func:`_index_probe`), so no assumption on how a diagram
    orders its states."""
    probe = _index_probe(context)
    rotations, quaternions = [], []
    for system in _leaf_systems(diagram):
        local = system.GetMyContextFromRoot(probe)
        for group, start in getattr(system, "rotation_states", lambda: ())():
            values = local.get_discrete_state(group).get_value()[start:start + 9]
            rotations.append(np.rint(values).astype(int))
        quaternions += [block for _, block in _quaternions(system, local)]
    return rotations, quaternions


def _index_probe(context: Context) -> Context:
    """A copy of ``context`` whose every state coordinate holds its own index in
    :func:`_state_vector`."""
    probe = context.Clone()
    _set_state_vector(probe, np.arange(_state_vector(context).size, dtype=float))
    return probe


def _quaternions(system, probe: Context) -> list[tuple[str, np.ndarray]]:
    """(body name, the indices of its quaternion) of each floating body of ``system`` (none
    unless it is a MultibodyPlant), read from its context in :func:`_index_probe`."""
    if not isinstance(system, MultibodyPlant):
        return []
    positions = system.GetPositions(probe)
    found = []
    for index in system.GetFloatingBaseBodies():
        body = system.get_body(index)
        if body.has_quaternion_dofs():
            start = body.floating_positions_start()
            found.append((body.name(), np.rint(positions[start:start + 4]).astype(int)))
    return found


def _coordinate_names(diagram: Diagram, context: Context) -> tuple[list[str], dict[int, str]]:
    """The name of each entry of :func:`_state_vector` (see :meth:`PeriodMap.coordinate_names`),
    and the name of the floating body whose quaternion starts at each quaternion's first entry;
    found as :func:`_charts` finds the rotations. A system nested in a diagram is named by its
    path below ``diagram`` (``arm1_inverse_dynamics/pid``), so that every name is its own."""
    probe = _index_probe(context)
    root = diagram.GetSystemPathname()
    names = [f"[{i}]" for i in range(_state_vector(context).size)]
    bodies = {}
    for system in _leaf_systems(diagram):
        local = system.GetMyContextFromRoot(probe)
        label = system.GetSystemPathname().removeprefix(root + "::").replace("::", "/")
        plant = (list(system.GetStateNames(add_model_instance_prefix=True))
                 if isinstance(system, MultibodyPlant) else [])
        bodies |= {int(block[0]): name for name, block in _quaternions(system, local)}
        blocks = [("c", local.get_continuous_state_vector().CopyToVector())]
        blocks += [(str(group), local.get_discrete_state(group).get_value())
                   for group in range(local.num_discrete_state_groups())]
        own = getattr(system, "state_names", dict)()
        for group, values in blocks:
            entries = own.get(int(group)) if group != "c" else None
            for k, index in enumerate(np.rint(values).astype(int)):
                names[index] = (plant[k] if len(plant) == len(values)
                                else f"{label}.{entries[k]}" if entries
                                else f"{label}[{group}][{k}]")
    return names, bodies


def _leaf_systems(diagram: Diagram):
    for system in diagram.GetSystems():
        if isinstance(system, Diagram):
            yield from _leaf_systems(system)
        else:
            yield system


def _tangent_space(x0: np.ndarray, f0: np.ndarray, rotations, quaternions):
    """(T, P, scales): T's columns are the state's tangent directions at ``x0`` (unit vectors
    for plain coordinates; R₀ [e_k]× for a rotation matrix, ½ q₀ ⊗ (0, e_k) for a quaternion: a
    turn of the body by e_k), P reads a state change at ``f0`` back in the same coordinates (a
    rotation matrix change δR as vee(skew(R₁ᵀ δR)), a quaternion change as 2 vec(q₁* ⊗ δq)):
    at a fixed point P T = I. ``scales``: each direction's finite-difference scale, max(1, |x|)
    for a plain coordinate, 1 (rad) for a turn."""
    size = x0.size
    plain = _plain_coordinates(size, rotations, quaternions)
    count = plain.size + 3 * (len(rotations) + len(quaternions))
    tangent = np.zeros((size, count))
    read_back = np.zeros((count, size))
    tangent[plain, np.arange(plain.size)] = 1.0
    read_back[np.arange(plain.size), plain] = 1.0
    scales = np.ones(count)
    scales[:plain.size] = np.maximum(1.0, np.abs(x0[plain]))
    column = plain.size
    for block in rotations:
        R0, R1 = x0[block].reshape(3, 3), f0[block].reshape(3, 3)
        for k in range(3):
            tangent[block, column + k] = (R0 @ _hat(np.eye(3)[k])).reshape(9)
            # vee(skew(R₁ᵀ δR)), linear in δR (row-major): row k of that map
            read_back[column + k, block] = _vee_skew_row(R1, k)
        column += 3
    for block in quaternions:
        q0, q1 = x0[block], f0[block]
        for k in range(3):
            tangent[block, column + k] = 0.5 * _quaternion_product(q0, np.r_[0.0, np.eye(3)[k]])
            # 2 vec(q₁* ⊗ δq): row k of that linear map of δq
            read_back[column + k, block] = [
                2.0 * _quaternion_product(_conjugate(q1), np.eye(4)[m])[1 + k] for m in range(4)]
        column += 3
    return tangent, read_back, scales


def _plain_coordinates(size: int, rotations, quaternions) -> np.ndarray:
    """The indices of the state's coordinates outside every rotation and quaternion block."""
    charted = np.zeros(size, dtype=bool)
    for block in [*rotations, *quaternions]:
        charted[block] = True
    return np.flatnonzero(~charted)


def _discrete_vector(values) -> np.ndarray:
    """Every group of a ``DiscreteValues``, concatenated."""
    return np.concatenate([values.get_vector(group).CopyToVector()
                           for group in range(values.num_groups())])


def _hat(w: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])


def _vee_skew_row(R1: np.ndarray, k: int) -> np.ndarray:
    """Row k of the linear map δR (row-major 9) -> vee((A − Aᵀ)/2), A = R₁ᵀ δR."""
    row = np.empty(9)
    for m in range(9):
        delta = np.zeros(9)
        delta[m] = 1.0
        A = R1.T @ delta.reshape(3, 3)
        skew = 0.5 * (A - A.T)
        row[m] = (skew[2, 1], skew[0, 2], skew[1, 0])[k]
    return row


def _quaternion_product(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a ⊗ b, w x y z."""
    w1, v1, w2, v2 = a[0], a[1:], b[0], b[1:]
    return np.r_[w1 * w2 - v1 @ v2, w1 * v2 + w2 * v1 + np.cross(v1, v2)]


def _conjugate(q: np.ndarray) -> np.ndarray:
    return np.r_[q[0], -q[1:]]


def _period_map(diagram: Diagram, context: Context, period: float,
                simulator_config: SimulatorConfig, use_simulator: bool = False):
    """x -> the diagram's state one ``period`` after ``context`` started at state x (the state
    vector of :func:`_state_vector`): by :func:`_advance_one_period` where it applies (see the
    module docstring), else (or with ``use_simulator``) by a ``Simulator``."""
    start = context.get_time()
    substeps = _fixed_substeps(period, simulator_config)
    plants = _continuous_plants(diagram)
    # Stepped directly only with one periodic timing of all discrete updates (Drake's
    # EvalUniquePeriodicDiscreteUpdate) and continuous state in MultibodyPlants alone.
    if (substeps and not use_simulator and plants
            and diagram.GetUniquePeriodicDiscreteUpdateAttribute() is not None):
        work = context.Clone()

        def advance(x: np.ndarray) -> np.ndarray:
            # Only what differs from ``context`` is set: the stages' caches that depend on
            # neither (their parameters, an arm's kinematics) stay valid between columns.
            work.SetTime(start)
            _set_changed_state(work, x, x_reference)
            _advance_one_period(diagram, plants, work, period / substeps, substeps)
            after = _state_vector(work)
            _set_state_vector(work, x_reference)  # a period changed every block
            return after

        x_reference = _state_vector(context)
        advance.direct = True  # a period is the discrete update, then the plants' steps
        return advance
    simulator = Simulator(diagram, diagram.CreateDefaultContext())
    ApplySimulatorConfig(simulator_config, simulator)
    params = InitializeParams(suppress_initialization_events=True)

    def advance(x: np.ndarray) -> np.ndarray:
        sim_context = simulator.get_mutable_context()
        sim_context.SetTimeStateAndParametersFrom(context)
        _set_state_vector(sim_context, x)
        simulator.Initialize(params)
        simulator.AdvanceTo(start + period)
        return _state_vector(simulator.get_context())

    return advance


def _fixed_substeps(period: float, simulator_config: SimulatorConfig) -> int:
    """m when ``simulator_config`` is fixed-step semi-explicit Euler with period = m steps,
    else 0."""
    if (simulator_config.integration_scheme != "semi_explicit_euler"
            or simulator_config.use_error_control or simulator_config.max_step_size <= 0.0):
        return 0
    substeps = round(period / simulator_config.max_step_size)
    if substeps < 1 or abs(substeps * simulator_config.max_step_size - period) > 1e-12 * period:
        return 0
    return substeps


def _continuous_plants(diagram: Diagram) -> list | None:
    """The MultibodyPlants that hold all of ``diagram``'s continuous state, or None if some
    other system has continuous state too (then :func:`_advance_one_period` does not apply)."""
    plants = []
    for system in diagram.GetSystems():
        if system.num_continuous_states() == 0:
            continue
        if not isinstance(system, MultibodyPlant):
            return None
        plants.append(system)
    return plants


def _advance_one_period(diagram: Diagram, plants: list, context: Context, step: float,
                        substeps: int) -> None:
    """One control period of ``context`` in place: the periodic discrete update at its time,
    then ``substeps`` semi-explicit Euler steps of ``step`` of the ``plants`` (Drake's
    ``SemiExplicitEulerIntegrator``: v ← v + h v̇, then q ← q + h N(q) v with the new v)."""
    # A write of the time or the continuous state sends out-of-date notifications through the
    # whole diagram: each step writes both in one call (three writes took 10 % of a check).
    context.SetDiscreteState(diagram.EvalUniquePeriodicDiscreteUpdate(context))
    start = context.get_time()
    contexts = [plant.GetMyMutableContextFromRoot(context) for plant in plants]
    # The diagram's continuous state is its plants' [q; v], plant after plant.
    blocks, offset = [], 0
    for plant in plants:
        nq, nv = plant.num_positions(), plant.num_velocities()
        blocks.append((slice(offset, offset + nq), slice(offset + nq, offset + nq + nv)))
        offset += nq + nv
    for k in range(substeps):
        derivatives = diagram.EvalTimeDerivatives(context).CopyToVector()
        x = context.get_continuous_state_vector().CopyToVector()
        for plant, plant_context, (q, v) in zip(plants, contexts, blocks, strict=True):
            x[v] += step * derivatives[v]
            x[q] += step * plant.MapVelocityToQDot(plant_context, x[v])
        context.SetTimeAndContinuousState(start + (k + 1) * step, x)


def spectral_radius(multipliers: np.ndarray) -> float:
    """max |μ| over the multipliers that carry dynamics (not within REDUNDANT_TOLERANCE of 1)."""
    dynamic = multipliers[np.abs(multipliers - 1.0) > REDUNDANT_TOLERANCE]
    return float(np.abs(dynamic).max()) if dynamic.size else 0.0


def simulator_from(diagram: Diagram, simulator_config: SimulatorConfig,
                   context: Context | None = None) -> Simulator:
    """A Simulator of ``diagram`` with ``simulator_config`` applied, from a clone of ``context``
    (default: the diagram's default context) at that context's time, not initialized.
    (ApplySimulatorConfig alone puts the context at the config's ``start_time``, 0; a held
    context's time sets what its task commands, the squeeze and the contact force on their
    profiles.)"""
    simulator = Simulator(diagram) if context is None else Simulator(diagram, context.Clone())
    ApplySimulatorConfig(simulator_config, simulator)
    if context is not None:
        simulator.get_mutable_context().SetTime(context.get_time())
    return simulator


def initial_spectral_radius(diagram: Diagram, period: float,
                            simulator_config: SimulatorConfig,
                            context: Context | None = None,
                            memo: RadiusMemo | None = None) -> float:
    """The spectral radius of the closed loop at the diagram's initial state (at rest, t = 0), or
    at ``context`` (a state at rest, before the initialization events, which this runs); with a
    ``memo``, served from it where it holds the same map (:func:`memo_radius`)."""
    if memo is None:
        return spectral_radius(initial_multipliers(diagram, period, simulator_config, context))
    return memo_radius(diagram, primed_context(diagram, simulator_config, context), period,
                       simulator_config, memo)[0]


def initial_multipliers(diagram: Diagram, period: float, simulator_config: SimulatorConfig,
                        context: Context | None = None) -> np.ndarray:
    """The multipliers :func:`initial_spectral_radius` takes the radius of, at
    :func:`primed_context`."""
    return closed_loop_multipliers(diagram, primed_context(diagram, simulator_config, context),
                                   period, simulator_config)


def primed_context(diagram: Diagram, simulator_config: SimulatorConfig,
                   context: Context | None = None) -> Context:
    """A clone of ``context`` (default: the diagram's default context) after its
    initialization events, every system with a ``prime(context)`` method primed: a system
    whose state is a memory of the loop's own signals, empty at the start (a drive's delay
    line, :class:`~drake_coop.systems.drive_faults.TorqueDelay`), is filled with them, as at
    rest, so that its dynamics are in the period's map."""
    simulator = simulator_from(diagram, simulator_config, context)
    simulator.Initialize()
    root = simulator.get_mutable_context()
    for system in _leaf_systems(diagram):
        if callable(getattr(system, "prime", None)):
            system.prime(system.GetMyMutableContextFromRoot(root))
    return root
