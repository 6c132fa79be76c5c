# The default slime: a ball of about 10k particles dropped onto a floor. It
# flattens on impact, springs back part of the way and keeps the rest.
name: slime drop
spacing: 0.01            # 1 cm between particles
density: 1000.0
alpha: 0.2               # mostly elastic (shape matching), one fifth fluid (SPH)
bodies:
  - shape: sphere
    center: [0.0, 0.0, 0.25]
    radius: 0.134
time:
  dt: 0.002
  steps: 750             # 1.5 s
effects:
  gravity:
    g: [0.0, 0.0, -9.81]
  sph:
    kernel_radius: 2.0
    sound_speed: 3.0
    viscosity: 0.1
  shape_matching:
    stiffness: 0.1
    cluster_radius: 1.8
    lag: 50               # the reference is the shape 0.1 s before
    cluster_refresh: 5    # rebuild clusters every 5 steps (torn links drop every step)
    reference: lagged
  boundary:
    box: {min: [-0.6, -0.6, 0.0], max: [0.6, 0.6, 1.0]}
    friction: 0.3
    restitution: 0.0
