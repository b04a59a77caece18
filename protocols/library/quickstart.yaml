# Quickstart: a small blinded crossover that runs in a couple of minutes on two cores.
#
# Four virtual subjects each walk four daily sessions of 100 strides. In two of them the
# Harmonic-RL agent adapts the knee's impedance in all four phases (continuing from its
# previous agent day); in the other two the knee keeps its body-mass-normalised impedance.
# All four phases, not the paper's swing extension alone: on this walker the best fixed
# swing-extension setting gains 0-6 % of the knee RMSE, all four phases 44-47 %
# (benchmarks/ceiling_table.py); tuning swing extension alone here measured rl - naive
# +0.08 deg (0.03 to 0.13), all four -0.47 deg (-0.81 to -0.13), allocation secret 0*32.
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
  phases: [stf, ste, swf, swe]
outcome:
  primary: knee_rmse_deg
  window_strides: 50
  target: normative
protocol:
  kind: blinded_crossover
  days: 4
  strides_per_day: 100
  design: random_balanced
