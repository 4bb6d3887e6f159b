# SPEC §5, displacement drive.  From rest, x_0 ramps at -0.01 m/s for 1 s
# (lengthening at constant speed) with a = 1, then is held for 1 s.
# The output is the contractile force P_kurcz.
name: isokinetic_isometric
description: Constant-speed lengthening then isometric hold, fully activated
phases:
  - {name: isokinetic, drive: displacement, duration: 1.0, displacement: 0.0, velocity: -0.01, activation: 1.0}
  - {name: isometric, drive: displacement, duration: 1.0, velocity: 0.0, activation: 1.0}
