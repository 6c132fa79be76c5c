# The default slime (default.yaml) on the explicit reference integrator, about ten
# substeps per 1/60 s: the figures the large-step one is measured against.
# Steered by one keyframe: by 0.5 s (step 30) the ball,
# dropped on the floor, should lie there as a five-pointed star (the paper's
# figure 4). Method (ii): the shape-matching reference moves toward the star,
# and (control.arrival: on_time, the default) the body is steered in its last
# 0.2 s to arrive on time, at rest, and held there.
name: slime to star
spacing: 0.01
density: 1000.0
alpha: 0.2
bodies:
  - shape: sphere
    center: [0.0, 0.0, 0.25]
    radius: 0.134
time:
  dt: 0.0166667   # 1/60 s: what the node publishes, each step split where the physics needs it
  steps: 42       # 0.7 s
  adaptive: {max_substeps: 64}  # substeps chosen every step (sound speed, CFL, forces): about 10 here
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
  pose_time: 0.0189824
