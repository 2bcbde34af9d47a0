"""The baseline of hybrid position/force control at object level (YAML tag
``!HybridForcePosition``).

Raibert & Craig, "Hybrid position/force control of manipulators", ASME J. Dynamic Systems,
Measurement, and Control 103(2), 1981: a selection Σ = n nᵀ splits the task space into the
force-controlled direction (the surface normal n, ``cell.surface_normal``) and the
position-controlled ones (I − Σ); for cooperating arms the selection is applied to the object's
motion (e.g. Uchiyama & Dauchez, IEEE ICRA 1988; the paper's references [3], [4]). Here the force
loop is explicit, with integral action on the *measured* contact force (the cell's contact wrench
port), and acts through the object's desired position
(:class:`~drake_coop.systems.hybrid_force_position.HybridForcePosition`):

    x_oc, h_ext,c, measured contact wrench ─> HybridForcePosition ─ x_od ─> ObjectToEndEffectors
        ─ x_id ─> InternalImpedance_i ─ x_ir ─> MotionController_i ─ τ_i ─> cell

with x_od = x_oc − δ n, δ̇ = k_i (f_c − f); orientation and the tangential directions are
position controlled on x_oc. Downstream everything is the paper's cascade without its external
stage (exactly :func:`~drake_coop.diagrams.controllers.heck_cascade.add_internal_impedance_only`
with x_od in place of x_oc): the internal impedance and the motion controllers are kept so that a
comparison with :class:`~drake_coop.config.controllers.HeckCascade` isolates the
object–environment part, the external impedance on a model (16)–(21) against a measured-force
loop with a selection.

The gain: k_i = ``force_bandwidth`` / ``environment_stiffness``. If the object tracks x_od
exactly, the contact force on a spring s_env obeys ḟ = k_i s_env (f_c − f), a first-order loop
with its pole at k_i s_env; the default puts it at the bandwidth of the paper's external
impedance, √(98.7 / 0.1) = 31.4 rad/s, for the *model* stiffness 1e4 N/m (k_i = 3.14e-3
m/(N s)). The stage feeds the offset's rate and acceleration forward consistently, so the
internal impedance and the motion controllers do track x_od
(:mod:`drake_coop.systems.hybrid_force_position`). The controller never reads the real
environment (``plant.environment``): a stiffer real surface raises the loop's pole in proportion
and the loop still settles on the measured force (on the paper's task with a 3e4 or 1e5 N/m
surface it reached 5.01 N where the cascade, which trusts its model (19), pressed 14.8 N and
47 N; ``tests/diagrams/test_hybrid_force_position.py``). Anti-windup: δ is clamped to [0,
``max_depth``] (the stage's docstring says why).
"""


from pydrake.systems.framework import DiagramBuilder

from drake_coop.config.controllers import HybridForcePosition
from drake_coop.diagrams.cell import Cell
from drake_coop.diagrams.controllers.base import Commands, ControllerParts
from drake_coop.diagrams.controllers.heck_cascade import _add_cascade
from drake_coop.systems.hybrid_force_position import HybridForcePosition as HybridStage


def add_hybrid_force_position(builder: DiagramBuilder, cell: Cell, commands: Commands,
                              config: HybridForcePosition,
                              tuning: list[tuple] | None = None) -> ControllerParts:
    """The hybrid stage on x_oc, h_ext,c and the cell's measured contact wrench, then the
    cascade's internal impedance and motion controllers on its x_od (see the module docstring).

    ``tuning`` gives each arm's (D_i, S_i, B_i), as for the cascade
    (:func:`~drake_coop.diagrams.controllers.heck_cascade.add_heck_cascade`; the registry's
    ``add_tuned``).
    """
    stage = builder.AddSystem(HybridStage(
        normal=cell.surface_normal, integral_gain=config.integral_gain,
        max_depth=config.max_depth, period=1.0 / config.rate))
    builder.Connect(commands.commanded_motion, stage.GetInputPort("commanded_motion"))
    builder.Connect(commands.commanded_contact_wrench,
                    stage.GetInputPort("commanded_contact_wrench"))
    builder.Connect(cell.ball_contact_wrench_output_port(), stage.GetInputPort("contact_wrench"))
    parts = _add_cascade(builder, cell, commands, config, tuning, external=False,
                         desired_object_motion=stage.GetOutputPort("desired_motion"))
    parts.stages["hybrid_force_position"] = stage
    return parts
