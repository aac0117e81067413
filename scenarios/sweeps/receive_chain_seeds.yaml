# scenarios/receive_chain.yaml over 10 seeds: the motion is deterministic, so the seed changes
# the tracker noise and the thermal noise (one realisation per seed, shared by the estimators).
# The table has each estimator's prospective and hybrid NRMSE and the run's noise floor;
# results/receive_chain_discussion.md discusses it.
name: receive_chain_seeds
scenario: ../receive_chain.yaml
output: ../../results/receive_chain_seeds/seeds.csv
grid:
  seed: {range: [0, 10]}
