# A 1 kg slime cube (the firm slime of gripper_lift.yaml) dropped from 1 cm onto a plate
# collider, with no walls: once it rests, the plate's reported force is its
# weight, and every step the body's momentum changes by exactly gravity's
# impulse plus minus the plate's (scripts/collider_figures.py measures both).
name: plate weigh
spacing: 0.01
density: 1000.0
alpha: 0.2
bodies:
  - shape: box
    center: [0.0, 0.0, 0.06]   # 10 x 10 x 10 particles, its bottom layer 1 cm above the plate
    size: [0.1, 0.1, 0.1]
time:
  dt: 0.0166667   # 1/60 s: what the node publishes
  steps: 90       # 1.5 s: the impact and the slump are over by 1 s, the last 0.5 s is the weighing
  integrator: sweeps  # as default.yaml: two substeps per 1/60 s, more while a particle would cross a spacing in one
  substeps: 2
  adaptive: {cfl: 1.0, force: null, sound: null}
effects:
  gravity: {}
  sph: {sound_speed: 3.0, viscosity_rate: 52.6803}
  # firm (lag_time 3 s): it comes to rest as a slumped block; the default slime (0.1 s) still spreads over the
  # plate at 1.5 s, one or two particles thick
  shape_matching: {response_time: 0.008, damping_time: 0.000994, cluster_radius: 1.8, lag_time: 3.0, refresh_time: 0.01}
  colliders:
    shapes:
      - name: plate    # 40 x 40 x 2 cm, its top face at z = 0: wide enough that the slumped cube stays on it
        shape: box
        size: [0.4, 0.4, 0.02]
        position: [0.0, 0.0, -0.01]
