# SPEC §5, force drive.  P_zew = 10 N from t = 0 with the muscle passive
# (it lengthens); at t = 1 s full activation (20 N internal) while P_zew stays
# (it shortens).  Static state = the last sample of each phase.
name: eccentric_concentric
description: Eccentric then concentric exertion under a constant 10 N external force
phases:
  - {name: eccentric, drive: force, duration: 1.0, external_force: 10.0, activation: 0.0}
  - {name: concentric, drive: force, duration: 1.0, external_force: 10.0, activation: 1.0}
