# Two slimes, each steered by its own keyframes (keyframes[k].body): the left
# ball, dropped, lies as a star by 0.5 s; the right one, dropped from higher,
# as a torus by 0.8 s. Each is steered as it would be alone (its own pairing,
# pose and reference), the other meanwhile moving freely; a keyframe without a
# body steers every particle of the run as one body (default.yaml).
name: two bodies, two shapes
spacing: 0.01
quality: default
density: 1000.0
alpha: 0.2
bodies:
  - {shape: sphere, center: [-0.3, 0.0, 0.2], radius: 0.1}
  - {shape: sphere, center: [0.3, 0.0, 0.3], radius: 0.1}
time:
  dt: 0.0166667   # 1/60 s: what the node publishes
  steps: 60       # 1 s
effects:
  gravity: {}
  sph: {sound_speed: 3.0, viscosity_rate: 52.6803}
  shape_matching: {response_time: 0.0189824, damping_time: 0.000994, cluster_radius: 1.8, lag_time: 0.1, refresh_time: 0.01}
  boundary:
    box: {min: [-0.6, -0.6, 0.0], max: [0.6, 0.6, 1.0]}
    friction: 0.3
keyframes:
  - {id: star, body: 0, mesh: ../meshes/star.stl, time: 0.5, position: [-0.3, 0.0, 0.047], fit_volume: true}
  - {id: torus, body: 1, mesh: ../meshes/torus.stl, time: 0.8, position: [0.3, 0.0, 0.045], fit_volume: true}
control:
  method: reference
  after_last: hold
  liveliness: 0.5
