# The default slime steered by one keyframe: by step 240 (0.48 s) the ball,
# dropped on the floor, should lie there as a five-pointed star (the paper's
# figure 4). Method (ii): the shape-matching reference moves toward the star.
name: slime to star
spacing: 0.01
density: 1000.0
alpha: 0.2
bodies:
  - shape: sphere
    center: [0.0, 0.0, 0.25]
    radius: 0.134
time:
  dt: 0.002
  steps: 360
effects:
  gravity: {}
  sph: {sound_speed: 3.0, viscosity: 0.1}
  shape_matching: {stiffness: 0.1, cluster_radius: 1.8, lag: 50, cluster_refresh: 5}
  boundary:
    box: {min: [-0.6, -0.6, 0.0], max: [0.6, 0.6, 1.0]}
    friction: 0.3
keyframes:
  - id: star
    mesh: ../meshes/star.stl     # 0.01 m^3, the ball's volume
    step: 240
    position: [0.0, 0.0, 0.062]  # resting on the floor (the prism is 12.4 cm tall)
control:
  method: reference
  after_last: hold
  pose_gain: 0.1
