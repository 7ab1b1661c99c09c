"""Task families: one module each, one contract — ``lower(task, ctx) -> Rows``.

See :mod:`lexstack.compiler.lowering` for the decision variables and parameters.
"""
from __future__ import annotations

from lexstack.dsl import spec as S

from . import (acceleration_limits, capture_point, com, equations_of_motion, expression, force_regularization,
               frame_orientation, frame_position, friction_cone, joint_limits, posture, torque_limits,
               velocity_damper, velocity_limits)

LOWERINGS = {
    S.JointLimits: joint_limits.lower,
    S.VelocityLimits: velocity_limits.lower,
    S.AccelerationLimits: acceleration_limits.lower,
    S.TorqueLimits: torque_limits.lower,
    S.VelocityDamper: velocity_damper.lower,
    S.Posture: posture.lower,
    S.FramePosition: frame_position.lower,
    S.FrameOrientation: frame_orientation.lower,
    S.CenterOfMass: com.lower,
    S.CapturePoint: capture_point.lower,
    S.FrictionCone: friction_cone.lower,
    S.ForceRegularization: force_regularization.lower,
    S.EquationsOfMotion: equations_of_motion.lower,
    S.Expression: expression.lower,
}
