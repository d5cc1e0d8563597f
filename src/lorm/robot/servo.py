"""Servo models: how the 20 Dynamixel MX-28 servos are simulated (FACTS §3).

MuJoCo position actuators give a torque ``tau = kp (target - q) - kv qdot`` clipped to the force
range. Two models are offered; every result in docs/RESULTS.md says which one it used.

``webots`` (default)
    Webots' motor model, which the paper's numbers come from. Webots position control is a velocity
    servo: commanded speed ``v = P (target - q)`` with P = 10 [1/s], realised with at most 2.5 N·m.
    A stiff velocity loop ``tau = K_v (v - qdot)`` with K_v = 5 N·m·s/rad is the position actuator
    kp = P·K_v = 50 N·m/rad, kv = 5 N·m·s/rad. Joint damping 0.002 and friction loss 0.025 are the
    Webots values (FACTS §3). Webots also caps v at 12.26 rad/s, reached only for errors beyond
    12.26 / 10 = 1.23 rad, which the 2.5 N·m limit makes unreachable in walking, so no cap is added.
``pd``
    A stiff PD servo closer to the MX-28 firmware loop (kp 20 N·m/rad, joint damping 0.5, armature
    0.02). It walks the same gait faster (about 0.14 m/s versus 0.08 m/s, measured in a prototype).

Both keep the 2.5 N·m stall torque of the MX-28 at 12 V. See docs/SERVOS.md for step responses.
"""

from __future__ import annotations

from dataclasses import dataclass

from lorm.robot.constants import TORQUE_LIMIT_NM


@dataclass(frozen=True)
class ServoModel:
    """Parameters of one servo model (applied to all 20 joints)."""

    name: str
    kp: float  # position gain [N·m/rad]
    kv: float  # actuator velocity gain [N·m·s/rad]
    damping: float  # passive joint damping [N·m·s/rad]
    armature: float  # reflected rotor inertia [kg·m²]
    frictionloss: float  # dry friction [N·m]
    torque_limit: float = TORQUE_LIMIT_NM  # [N·m]


SERVO_MODELS: dict[str, ServoModel] = {
    "webots": ServoModel(
        "webots", kp=50.0, kv=5.0, damping=0.002, armature=0.001, frictionloss=0.025
    ),
    "pd": ServoModel("pd", kp=20.0, kv=0.0, damping=0.5, armature=0.02, frictionloss=0.025),
}
DEFAULT_SERVO = "webots"


def get_servo_model(name: str) -> ServoModel:
    """Return the servo model called ``name``; a clear error lists the valid names."""
    try:
        return SERVO_MODELS[name]
    except KeyError:
        raise ValueError(
            f"unknown servo model {name!r}; valid choices: {', '.join(sorted(SERVO_MODELS))}"
        ) from None
