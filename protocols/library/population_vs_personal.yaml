# Population vs personal: how much of the all-phase gain needs tuning per person?
#
# The best fixed setting of all four phases cuts the knee RMSE by 44-47 % on four bodies
# (benchmarks/ceiling_table.py), and one body's setting walked by another reaches 0.84-1.01 of
# that body's own gain (benchmarks/ceiling_transfer.py). Here each of 4 drawn subjects walks
# three arms in a random order: the naive controller; one population setting, the same for
# everyone (the mean of the scaled all-phase ceiling actions of four bodies outside this cohort:
# the default 1.75 m/75 kg man, drawn S007 and S001 of generate(CohortSpec(), 30, seed=2026) and
# a 1.64 m/92 kg woman; `python benchmarks/ceiling_transfer.py --ceiling-json F` prints it); and
# the subject's own best fixed setting (best_fixed, searched offline on the subject, the
# personal ceiling). Neither fixed arm learns: their training strides only warm them up.
# Measured here (kneestudy run population_vs_personal, 4 min on 2 cores; the report, and
# sessions.csv for the last contrast): population - naive -3.92 deg (-5.44 to -2.41), best_fixed
# - naive -4.44 deg (-5.22 to -3.65), the population setting at 0.71-1.13 of each subject's own
# gain (0.98, 1.13, 0.73, 0.71), population - best_fixed +0.51 deg (-0.89 to 1.91); no falls.
study:
  name: population-vs-personal
  seed: 20261224
  description: 4 subjects x naive, a population setting and their own best fixed setting
cohort:
  n: 4
  spec: default
learning:
  batch_size: 50
  target_samples: 1000
  phases: [stf, ste, swf, swe]
outcome:
  primary: knee_rmse_deg
  window_strides: 50
  target: normative
protocol:
  kind: tuner_comparison
  tuners:
    - name: naive
    - name: fixed
      label: population
      params:
        action: [0.354, 0.681, 0.17, 0.702, 0.69, 0.775, 0.56, -0.993, 0.188, -0.678, 0.017, -0.095]
    - name: best_fixed
  reference: naive
  strides: 50
  eval_strides: 60
  order: random
