# Quickstart: a small blinded crossover that runs in a couple of minutes on two cores.
#
# Four virtual subjects each walk four daily sessions of 100 strides. In two of them the
# Harmonic-RL agent adapts the knee's swing-extension impedance (continuing from its
# previous agent day); in the other two the knee keeps its body-mass-normalised impedance.
# Sessions are stored under the codes A and B only; the key is sealed in
# sealed/allocation_key.json. Run: kneestudy run quickstart --out study
study:
  name: quickstart
  seed: 20261213
  description: small blinded crossover (4 subjects x 4 days x 100 strides)
cohort:
  n: 4
  spec: default
learning:
  # Table I of the paper, with smaller batches to fit short sessions.
  batch_size: 25
  target_samples: 1000
outcome:
  primary: knee_rmse_deg
  window_strides: 50
  target: normative
protocol:
  kind: blinded_crossover
  days: 4
  strides_per_day: 100
  design: random_balanced
