# The 54 named muscle forms of SPEC §3 (Wojnicz & Wittbrodt 2012), as data.
# Name: M{model}_{type}_{origin letter}{insertion digit}, e.g. M1_I_A1.
# Point 0 is the insertion; element j joins point j to j+1, the last element
# joins the last point to the fixed origin.  Values are exact decimals: the
# IDE derivation reads them as rationals.
damping_factor: 0.1          # L_j = damping_factor * K_j  [s]
max_internal_force: 20.0     # F_max [N] at activation 1
lateral_stiffness:           # [N/m]
  A: 30000     # tendon
  B: 15000     # belly-tendon connection
  C: 5000      # belly fibres
  A1: 4286     # insertion tendon in series with the upper belly part
  B1: 3750
  C1: 2500
origin_letters: [A, B, C]    # sets K_{n-1}
types:
  I:                         # two tendons: the insertion tendon is passive
    contractile: belly       # elements 1..n-2
    insertion: {1: A, 2: B, 3: C}      # digit -> K_0
  II:                        # origin tendon only
    contractile: all_but_origin        # elements 0..n-2
    insertion: {1: A1, 2: B1, 3: C1}
models:
  M1:
    belly_stiffness: [5000, 1500, 5000]          # elements 1..n-2
    masses:                                      # [kg], point 0 first
      I:  [0.000816, 0.017712, 0.108275, 0.017712, 0.000816]
      II: [0.003895, 0.014633, 0.108275, 0.017712, 0.000816]
  M2:
    belly_stiffness: [937.5]
    masses:
      I:  [0.000816, 0.143700, 0.000816]
      II: [0.003895, 0.140621, 0.000816]
  M3:
    belly_stiffness: [5000, 3250, 1500, 3250, 5000]
    masses:
      I:  [0.000816, 0.004386, 0.025665, 0.0819927, 0.025665, 0.004386, 0.000816]
      II: [0.001925, 0.001971, 0.014633, 0.108275, 0.014633, 0.003079, 0.000816]
metadata:                    # not used by the dynamics
  belly_length: 0.211986     # [m]
  musculotendon_length: 0.328  # [m]
  tendon_diameter: 0.004     # [m]
