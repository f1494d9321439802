"""locobench.robots: everything the package knows about each shipped robot, one module per robot.

A robot module defines `spec()` (its RobotSpec; the MJCF is in assets/) and may define
`control()` (the stepping controllers' ControllerProfile), `training()` (the PPO recipe,
RobotTraining) and `benchmark()` (what the benchmark asks of it, RobotBenchmark). Each layer looks
its part up by the robot's name (envs.robots.robot_part) and, where the module has none, scales a
default from the robot's size (leg length and leg mass), so a new robot starts from sensible
values. A robot of another package is the same: a module with a `spec` factory (named
`package.module:spec` on the command line, or registered as an entry point) and, optionally, the
other three. Each function imports its layer's types itself, so loading a spec loads no
controller or trainer.
"""
