# A pure fluid (SPH only): the same ball splashes and spreads into a puddle.
name: fluid drop
spacing: 0.01
bodies:
  - shape: sphere
    center: [0.0, 0.0, 0.25]
    radius: 0.134
time:
  dt: 0.002
  steps: 500
effects:
  gravity: {}
  sph:
    sound_speed: 3.0
    viscosity_rate: 25.6466
  boundary:
    box: {min: [-0.6, -0.6, 0.0], max: [0.6, 0.6, 1.0]}
    friction: 0.1
