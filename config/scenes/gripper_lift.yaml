# Two gripper fingers (boxes) close on a sticky slime ball from both sides,
# squeeze it and lift it 10 cm off the floor: the whole ball comes up with
# them. The fingers are turned 20 degrees, their tips nearer each other than
# their tops (a V): upright fingers hold it only by friction and adhesion
# along their faces once the squeeze relaxes (the slime flows), which lifts
# it whole under the explicit integrator but leaves 14% on the floor under
# sweeps (measured); in the V the faces carry it. Works under both integrators
# (scripts/collider_figures.py measures it, test/test_collider_scenes.py
# keeps it).
name: gripper lift
spacing: 0.01
density: 1000.0
alpha: 0.2
bodies:
  - shape: sphere
    center: [0.0, 0.0, 0.05]   # resting on the floor: 515 particles, 0.52 kg
    radius: 0.05
time:
  dt: 0.0166667   # 1/60 s: what the node publishes
  steps: 132      # 2.2 s: settle 0.3, close 0.4, squeeze 0.2, lift 1.0, hold 0.3
  integrator: sweeps  # as default.yaml: two substeps per 1/60 s, more while a particle would cross a spacing in one
  substeps: 2
  adaptive: {cfl: 1.0, force: null, sound: null}
effects:
  gravity: {}
  sph: {sound_speed: 3.0, viscosity_rate: 52.6803}
  # firmer than the default slime (lag_time 0.1 s, response_time 19 ms): it keeps its shape for seconds instead
  # of flowing out between the fingers (the default's ball is squeezed out under them and stays on the floor)
  shape_matching: {response_time: 0.008, damping_time: 0.000994, cluster_radius: 1.8, lag_time: 3.0, refresh_time: 0.01}
  boundary:
    box: {min: [-0.3, -0.3, 0.0], max: [0.3, 0.3, 0.5]}
    friction: 0.3
  colliders:
    shapes:
      # 2 cm thick, 12 cm wide, 8 cm tall; the lowest corner 3 mm above the floor. Closed, the inner faces are
      # 4 cm apart at their tips (1 cm up) and 10 cm at their tops: the ball (10 cm, settled wider) is squeezed
      # at its lower half. Friction 1 and adhesion 3000 Pa (the sticky plate of test_colliders.py) keep it
      # from slipping down through the V under sweeps (friction 0.5 without adhesion drops it there).
      - name: left
        shape: box
        size: [0.02, 0.12, 0.08]
        friction: 1.0
        adhesion: 3000.0
        path:
          - {time: 0.0, position: [-0.093, 0.0, 0.044], orientation: [0.9848078, 0.0, -0.1736482, 0.0]}
          - {time: 0.3, position: [-0.093, 0.0, 0.044], orientation: [0.9848078, 0.0, -0.1736482, 0.0]}
          - {time: 0.7, position: [-0.043, 0.0, 0.044], orientation: [0.9848078, 0.0, -0.1736482, 0.0]}
          - {time: 0.9, position: [-0.043, 0.0, 0.044], orientation: [0.9848078, 0.0, -0.1736482, 0.0]}
          - {time: 1.9, position: [-0.043, 0.0, 0.144], orientation: [0.9848078, 0.0, -0.1736482, 0.0]}
      - name: right
        shape: box
        size: [0.02, 0.12, 0.08]
        friction: 1.0
        adhesion: 3000.0
        path:
          - {time: 0.0, position: [0.093, 0.0, 0.044], orientation: [0.9848078, 0.0, 0.1736482, 0.0]}
          - {time: 0.3, position: [0.093, 0.0, 0.044], orientation: [0.9848078, 0.0, 0.1736482, 0.0]}
          - {time: 0.7, position: [0.043, 0.0, 0.044], orientation: [0.9848078, 0.0, 0.1736482, 0.0]}
          - {time: 0.9, position: [0.043, 0.0, 0.044], orientation: [0.9848078, 0.0, 0.1736482, 0.0]}
          - {time: 1.9, position: [0.043, 0.0, 0.144], orientation: [0.9848078, 0.0, 0.1736482, 0.0]}
