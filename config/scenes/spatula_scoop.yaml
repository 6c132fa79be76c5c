# A spatula (a 3 mm blade, tipped 5 degrees so its leading edge is lowest)
# slides along the ground under a resting slime blob, against a stop, then
# rises 4 cm and levels out: the blob ends on the blade, off the ground. No
# walls (the ground and the stop are colliders too), so every impulse the
# slime gets is reported and the momentum balance can be checked.
name: spatula scoop
spacing: 0.01
density: 1000.0
alpha: 0.2
bodies:
  - shape: sphere
    center: [0.05, 0.0, 0.05]  # on the ground, its side 1.5 cm from the stop once settled: 515 particles
    radius: 0.05
time:
  dt: 0.0166667   # 1/60 s: what the node publishes
  steps: 104      # 1.73 s: settle 0.4, slide 0.53, lift 0.5, hold 0.3
  integrator: sweeps  # as default.yaml: two substeps per 1/60 s, more while a particle would cross a spacing in one
  substeps: 2
  adaptive: {cfl: 1.0, force: null, sound: null}
effects:
  gravity: {}
  sph: {sound_speed: 3.0, viscosity_rate: 52.6803}
  # firmer than the default slime (lag_time 0.1 s): the blob stays a blob instead of a puddle the blade smears
  shape_matching: {response_time: 0.008, damping_time: 0.000994, cluster_radius: 1.8, lag_time: 3.0, refresh_time: 0.01}
  colliders:
    shapes:
      # First in the list: a particle the blade and the ground both hold is settled against the ground last.
      # 22 x 20 cm, 3 mm (0.3 spacings) thick, turned 5 degrees about y; its leading edge's top corner is 0.5 mm
      # below the ground, so the blob's bottom layer meets the top face as a ramp, never the blade's end.
      # Friction 0.3: a free blade pushes a blob ahead of it (the ramp pushes forward with N sin 5 degrees,
      # friction more) -- the stop holds it while the blade slides under.
      - name: spatula
        shape: box
        size: [0.22, 0.2, 0.003]
        friction: 0.3
        path:
          - {time: 0.0, position: [-0.25971, 0.0, 0.00759], orientation: [0.9990482, 0.0, 0.0436194, 0.0]}
          - {time: 0.4, position: [-0.25971, 0.0, 0.00759], orientation: [0.9990482, 0.0, 0.0436194, 0.0]}
          # 0.5 m/s until its tip is 5 mm short of the stop
          - {time: 0.93, position: [0.00529, 0.0, 0.00759], orientation: [0.9990482, 0.0, 0.0436194, 0.0]}
          - {time: 1.43, position: [0.00529, 0.0, 0.04759]}  # up 4 cm and level
      - name: ground
        shape: plane   # z = 0, particles kept above
        friction: 0.3
      - name: stop    # a wall the blob is scooped against, like a pan's rim
        shape: box
        size: [0.02, 0.3, 0.1]
        position: [0.13, 0.0, 0.05]
        friction: 0.3
