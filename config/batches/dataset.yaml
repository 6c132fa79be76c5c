# A small data set of slime point clouds: two materials x two drop heights x two
# keyframe shapes x two seeds (16 jobs), each 0.5 s of the default scene up to its
# keyframe, recorded to MCAP (the topics sim_node publishes) for a perception model.
#   slime-batch config/batches/dataset.yaml --out runs/dataset
base: ../scenes/default.yaml
steps: 30
grid:
  alpha: [0.1, 0.3]
  bodies[0].center: [[0.0, 0.0, 0.2], [0.0, 0.0, 0.3]]
  keyframes[0].mesh: [../meshes/star.stl, ../meshes/torus.stl]
seeds: [0, 1]
jitter: 0.05
record: {mcap: true}
