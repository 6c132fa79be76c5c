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
  adaptive: {max_substeps: 64}  # substeps where the physics needs them (the impact): any dt, this slime
effects:
  gravity:
    g: [0.0, 0.0, -9.81]
  sph:
    kernel_radius: 2.0
    sound_speed: 3.0
    viscosity_rate: 52.6803   # 1/s: a 2 ms step removes 10% of the velocity difference
  shape_matching:
    response_time: 0.0189824  # s: a 2 ms step closes 10% of the way to the goal
    damping_time: 0.000994  # s: velocities settle onto that (80% in 2 ms, at the weight 0.8)
    cluster_radius: 1.8
    lag_time: 0.1         # the reference is the shape 0.1 s before
    refresh_time: 0.01    # rebuild clusters every 10 ms (torn links drop every step)
    reference: lagged
  boundary:
    box: {min: [-0.6, -0.6, 0.0], max: [0.6, 0.6, 1.0]}
    friction: 0.3
    restitution: 0.0
