# A rigid sphere (6 cm) driven at 1 m/s straight through a resting slime
# ball on the floor: the default slime's material, which parts around it and
# flows back behind. Its report gives the drag the slime puts on the sphere.
name: push sphere
spacing: 0.01
density: 1000.0
alpha: 0.2
bodies:
  - shape: sphere
    center: [0.0, 0.0, 0.08]   # 16 cm, resting on the floor: 2109 particles (the default's 26.8 cm has 10k)
    radius: 0.08
time:
  dt: 0.0166667   # 1/60 s: what the node publishes
  steps: 90       # 1.5 s: settle 0.5, cross 0.5, the wake 0.5
  integrator: sweeps  # as default.yaml: two substeps per 1/60 s, more while a particle would cross a spacing in one
  substeps: 2
  adaptive: {cfl: 1.0, force: null, sound: null}
effects:
  gravity: {}
  sph: {sound_speed: 3.0, viscosity_rate: 52.6803}
  shape_matching: {response_time: 0.0189824, damping_time: 0.000994, cluster_radius: 1.8, lag_time: 0.1, refresh_time: 0.01}
  boundary:
    box: {min: [-0.4, -0.3, 0.0], max: [0.4, 0.3, 0.5]}
    friction: 0.3
  colliders:
    shapes:
      - name: pusher
        shape: sphere
        radius: 0.03
        friction: 0.5
        path:   # its centre 4 cm up: through the settled ball's lower half, 1 cm clear of the floor
          - {time: 0.0, position: [-0.25, 0.0, 0.04]}
          - {time: 0.5, position: [-0.25, 0.0, 0.04]}
          - {time: 1.0, position: [0.25, 0.0, 0.04]}
