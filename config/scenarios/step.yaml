# SPEC §5, displacement drive.  x_0 held at 0, activation steps 0 -> 1 at t = 0.
name: step
description: Isometric activation step
phases:
  - {name: step, drive: displacement, duration: 1.0, displacement: 0.0, velocity: 0.0, activation: 1.0}
