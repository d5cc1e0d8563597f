"""`lorm robot`: a lorm controller on a Darwin-OP over its Dynamixel bus (CM-730 + 20 MX-28,
Protocol 1.0), and a simulated Darwin-OP on a pseudo-terminal to try it against (docs/HARDWARE.md).
No torch and no Stable-Baselines3 here; MuJoCo only in :mod:`lorm.hardware.sim`."""
