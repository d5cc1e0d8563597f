"""Traditional gait: the ROBOTIS Darwin-OP walking engine and its leg IK (FACTS §4)."""

from lorm.gait.engine import GaitParams, StepCommand, WalkingEngine
from lorm.gait.ik import foot_rotation, ik_to_servo, leg_fk, leg_ik, servo_to_ik

__all__ = [
    "GaitParams",
    "StepCommand",
    "WalkingEngine",
    "foot_rotation",
    "ik_to_servo",
    "leg_fk",
    "leg_ik",
    "servo_to_ik",
]
