# The numbers and claims of Wojnicz & Wittbrodt (2012), "Application of muscle model to the
# musculoskeletal modeling", Acta of Bioengineering and Biomechanics, that `muscle-ros reproduce`
# compares against, transcribed by hand from the study's text (tables and sections as numbered
# there).  Table 1 (masses) and Table 2 (belly stiffness) are the model itself: config/forms.yaml.
citation: "Wojnicz W., Wittbrodt E., Application of muscle model to the musculoskeletal modeling, Acta Bioeng. Biomech. 2012"

geometry:                     # Section 3, "The data for the numerical simulations"
  belly_length: 0.211986      # [m]
  musculotendon_length: 0.328 # [m]
  tendon_diameter: 0.004      # [m]

# Table 1 rounds every mass to 6 decimals.  The tendon end masses (0.000816 kg) are the
# tendon's two halves, rho * pi d^2/4 * (L_mt - L_b)/2, with rho = 1120 kg/m^3 (the density
# that rounds to Table 1's value; our assumption, the study cites its method to ref. [2]).
tendon_density: 1120.0        # [kg/m^3], assumption (see above)

table_3:                      # max(real(eigenvalue)) / min(real(eigenvalue)), by origin letter
  A: [378900, 433000]         # high stiffness model (A1, A2, A3)
  B: [195200, 251000]         # medium stiffness model (B1, B2, B3)
  C: [72730, 133000]          # low stiffness model (C1, C2, C3)

table_4:                      # eigenvalues of M1_I (the A1 modification, K = 30000, 5000, 1500, 5000, 30000) [1/s]
  form: M1_I_A1
  des:                        # [real, imag]
    - [-4291130.299, 0.0]
    - [-3845254.680, 0.0]
    - [-33832.017, 0.0]
    - [-30896.183, 0.0]
    - [-853.611, 0.0]
    - [-10.118, 0.0]
    - [-10.013, 0.012]
    - [-10.013, -0.012]
    - [-9.989, 0.011]
    - [-9.989, -0.011]
  ide:
    - [-4291130.299, 0.0]
    - [-198270.537, 0.0]
    - [-33044.889, 0.0]
    - [-4894.026, 0.0]
    - [-10.020, 0.0]
    - [-10.002, 0.002]
    - [-10.002, -0.002]
    - [-9.998, 0.0]

# Figures 9-12 are bar charts of the static relative error (DES - IDE)/DES [%] per
# modification; only the text's statements about them are transcribed (Section 3).
# outcome: large = "a large error", divergent = "divergent IDE numerical results",
# mismatch = "convergent ... that does not coincide with the DES", small = not singled out.
figures_9_12:
  M1_I:   {figure: 9,  large: [A1, B1, B2], note: "this error diminished as the stiffness decreased"}
  M1_II:  {figure: 10, large: [A1]}
  M2_I:   {figure: null, error_percent: 1.0e-9, note: "two stiffness types of model M2 have a very low error, 1e-9 %"}
  M2_II:  {figure: null, error_percent: 1.0e-9}
  M3_I:   {figure: 11, divergent: [A1, A2, A3, B1, B2, B3, C1, C2], mismatch: [C3]}
  M3_II:  {figure: 12, mismatch: [A1, A2, A3, B1, B2, B3, C1, C2, C3]}

# Section 3, isokinetic-isometric exertion (figures 21-26, IDE results): the force change at
# the start of the isometric exertion.
section_3_isometric_start:
  enhancement: [M1_I_A1, M2_I_A1, M1_II_A1, M2_II_A1, M3_II_A1]
  drop: [M3_I_A1]

# Figures 6-8 and 13-32: which runs the study plots (we plot ours for the same runs).
figures:
  displacements: {6: M1_I_A1, 7: M2_I_A1, 8: M3_I_A1}            # complex exertion
  des_ide: {13: [M1_I_A1, des], 14: [M1_I_A1, ide], 15: [M1_II_A1, des], 16: [M1_II_A1, ide],
            17: [M3_I_C3, des], 18: [M3_I_C3, ide], 19: [M3_II_C3, des], 20: [M3_II_C3, ide]}
  isokinetic_isometric: {21: M1_I_A1, 22: M2_I_A1, 23: M3_I_A1, 24: M1_II_A1, 25: M2_II_A1, 26: M3_II_A1}
  step: {27: M1_I_A1, 28: M2_I_A1, 29: M3_I_A1, 30: M1_II_A1, 31: M2_II_A1, 32: M3_II_A1}
