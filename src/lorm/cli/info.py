"""``lorm info``: the robot model's figures (mass, height, joints, timestep, torque limit)."""

from __future__ import annotations

from lorm.cli.common import print_json, servo_option


def run(args) -> None:
    from lorm.robot.info import robot_info

    info = robot_info(args.servo)
    if args.json:
        print_json(info)
        return
    print(f"Darwin-OP model (servo model: {info['servo']})")
    print(f"  total mass       {info['mass_kg']:.4f} kg")
    print(f"  standing height  {info['height_m']:.4f} m (zero pose, sole to top of head)")
    print(
        f"  timestep         {info['timestep'] * 1000:.1f} ms; control step {info['control_dt'] * 1000:.0f} ms"
    )
    print(f"  torque limit     {info['torque_limit_nm']} N·m")
    print("  joints (rad range):")
    for name in info["joints"]:
        lo, hi = info["joint_ranges"][name]
        print(f"    {name:10s} [{lo:+.2f}, {hi:+.2f}]")


def register(sub) -> None:
    """Add ``lorm info`` to the subcommands ``sub``."""
    p = sub.add_parser("info", help="robot model figures")
    p.add_argument("--json", action="store_true", help="print JSON instead of text")
    servo_option(p)
    p.set_defaults(func=run)
