# The default slime steered by one keyframe: by 0.5 s (step 30) the ball,
# dropped on the floor, should lie there as a five-pointed star (the paper's
# figure 4). Method (ii): the shape-matching reference moves toward the star,
# and (control.arrival: on_time, the default) the body is steered in its last
# 0.175 s to arrive on time with its own motion (control.liveliness 0.5), and
# held there. Stepped at quality: default (solver/quality.py: the large-step
# integrator, two substeps per 1/60 s; fast and accurate are the other presets,
# docs/performance.md gives each one's error and cost);
# default_explicit.yaml is the same slime on the explicit reference
# integrator, which every accuracy figure is measured against, arriving
# exactly and at rest (liveliness 0, as the accuracy figures were taken).
name: slime to star
spacing: 0.01
quality: default  # time.integrator sweeps, substeps 2, adaptive cfl 1.0; control pose_time 0.017, shape_time 0.0058
density: 1000.0
alpha: 0.2
bodies:
  - shape: sphere
    center: [0.0, 0.0, 0.25]
    radius: 0.134
time:
  dt: 0.0166667   # 1/60 s: what the node publishes
  steps: 42       # 0.7 s
effects:
  gravity: {}
  sph: {sound_speed: 3.0, viscosity_rate: 52.6803}
  shape_matching: {response_time: 0.0189824, damping_time: 0.000994, cluster_radius: 1.8, lag_time: 0.1, refresh_time: 0.01}
  boundary:
    box: {min: [-0.6, -0.6, 0.0], max: [0.6, 0.6, 1.0]}
    friction: 0.3
keyframes:
  - id: star
    mesh: ../meshes/star.stl     # 0.01 m^3, the ball's volume
    time: 0.5
    position: [0.0, 0.0, 0.062]  # resting on the floor (the prism is 12.4 cm tall)
control:
  method: reference
  after_last: hold
  # 0: arrive exactly and at rest; 1: equation 4 alone. 0.5 keeps the fall, the squash and the wobble (motion
  # kept 0.84 and jiggle 0.62 of the free body's on this star) and still arrives within 0.25 spacings
  liveliness: 0.5
