# The same motion, tracker, seeds and estimators as through_plane_mni152_seeds,
# with planar physics on the same brain: the motion-free slab of
# phantoms/mni152.yaml moved in-plane only, so that only the in-plane part of
# the motion reaches the image (the paper's model). The two tables differ
# only in the physics: their difference is what through-plane motion costs.
name: through_plane_mni152_planar_seeds
scenario: ../through_plane_mni152.yaml
output: ../../results/through_plane_mni152/seeds_planar.csv
grid:
  acquisition.physics: [planar]
  seed: {range: [0, 10]}
