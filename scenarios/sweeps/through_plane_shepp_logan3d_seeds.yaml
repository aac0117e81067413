# scenarios/through_plane_shepp_logan3d.yaml over 10 noise seeds: the motion is
# deterministic, the seed changes the tracker noise. mrisim figures summarises
# the table into results/through_plane_shepp_logan3d/seeds_summary.json;
# results/through_plane_discussion.md reads it beside the ACR phantom's and the
# brain's sweeps of the same scenario.
name: through_plane_shepp_logan3d_seeds
scenario: ../through_plane_shepp_logan3d.yaml
output: ../../results/through_plane_shepp_logan3d/seeds.csv
grid:
  seed: {range: [0, 10]}
