# Two slime blobs side by side, pushed together: kept in contact, they merge
# into one body (the lagged reference shape links them).
name: two blobs merge
spacing: 0.01
alpha: 0.5
bodies:
  - {shape: sphere, center: [-0.07, 0.0, 0.08], radius: 0.06, velocity: [0.3, 0.0, 0.0]}
  - {shape: sphere, center: [0.07, 0.0, 0.08], radius: 0.06, velocity: [-0.3, 0.0, 0.0]}
time:
  dt: 0.002
  steps: 750
effects:
  gravity: {}
  sph: {sound_speed: 3.0, viscosity_rate: 52.6803}
  shape_matching: {response_time: 0.00288539, damping_time: 0.00144270, lag_time: 0.01}
  boundary:
    box: {min: [-0.6, -0.6, 0.0], max: [0.6, 0.6, 1.0]}
