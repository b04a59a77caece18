# Walker validation: the credibility evidence of the virtual cohort, in the terms of ASME V&V 40
# and the FDA's 2023 guidance on computational models (verification, validation, sensitivity).
#
# Thirty subjects of the default population each walk the naive controller for 30 strides under
# 15 conditions: the nominal walker; the same walker at two finer physics timesteps (halving,
# for the observed order of convergence); and six walker assumptions scaled down and up by a
# quarter, one at a time. Every condition of a subject walks on that subject's one seed (common
# random numbers). The report judges the nominal walk by gait/data/reference_ranges.csv (a copy
# goes into the study folder) and opens with a credibility summary.
# Run: kneestudy run walker_validation --out validation
study:
  name: walker-validation
  seed: 20261218
  description: 30 subjects x 15 conditions x 30 naive strides (verification, validation, sensitivity)
cohort:
  n: 30
  spec: default
outcome:
  window_strides: 20
  target: normative
protocol:
  kind: walker_validation
  strides: 30
  timesteps_s: [0.0005, 0.00025]
  sensitivity:
    - parameter: contact_stiffness
      factors: [0.8, 1.25]
    - parameter: contact_damping
      factors: [0.8, 1.25]
    - parameter: prosthetic_ankle_stiffness
      factors: [0.8, 1.25]
    - parameter: prosthesis_mass
      factors: [0.8, 1.25]
    - parameter: balance_gains
      factors: [0.8, 1.25]
    - parameter: gait_noise
      factors: [0.8, 1.25]
