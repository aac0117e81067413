# scenarios/paper_fig2_slice_mni152.yaml over 10 noise seeds: the motion is deterministic, the
# seed changes the tracker noise. mrisim figures summarises the table into
# results/paper_fig2_slice_mni152/seeds_summary.json; results/through_plane_discussion.md reads it
# beside the ACR phantom's sweep of the same scenario.
name: paper_fig2_slice_mni152_seeds
scenario: ../paper_fig2_slice_mni152.yaml
output: ../../results/paper_fig2_slice_mni152/seeds.csv
grid:
  seed: {range: [0, 10]}
