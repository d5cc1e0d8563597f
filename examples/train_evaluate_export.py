"""Train, evaluate and export a policy from Python with lorm's public API (docs/guide/api.md).

    python examples/train_evaluate_export.py                     # about 2-3 minutes on 2 cores
    python examples/train_evaluate_export.py --onnx robot.onnx   # and an ONNX graph for the robot

Task fast on plain ground, from scratch, with the `tuned` preset; one evaluation episode of 480
control steps (15 s); the run's last checkpoint exported as OUT.zip (+ OUT.json). The ONNX export
needs `pip install -e '.[export]'`. The run folder OUT is replaced if it exists."""

import argparse

import lorm

parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
parser.add_argument("--out", default="runs/api-example", help="run folder (default: %(default)s)")
parser.add_argument("--total-steps", type=int, default=300_000, help="samples (default 300000)")
parser.add_argument("--num-envs", type=int, default=32, help="simulations (default 32)")
parser.add_argument("--onnx", help="also write this ONNX file for lorm.controller (default: none)")
args = parser.parse_args()
try:  # a bad value is refused, naming it, before any work
    run = lorm.train(args.out, preset="tuned", total_steps=args.total_steps,
                     num_envs=args.num_envs, overwrite=True)  # fmt: skip
except ValueError as exc:
    parser.error(str(exc))
m = lorm.evaluate(run, steps=480, seed=10).metrics
print(f"walked {m['mean_speed_mps']:.3f} m/s, {m['forward_distance_m']:.2f} m, fell: {m['fell']}")
policy = lorm.export_policy(args.out, f"{args.out}.zip")  # its last checkpoint, with metadata
print(f"wrote {policy}", *([lorm.export_policy(policy, onnx=args.onnx)] if args.onnx else []))
