# Two materials (docs/materials.md): a firm ball of slime dropped onto a runny puddle. The ball keeps most
# of its round shape (alpha 0.05) and sinks through the puddle, which flows away from it (alpha 0.95, a low
# viscosity); the two never merge (no shape-matching cluster spans two materials) and their pressure keeps
# them apart.
name: firm ball onto a runny puddle
spacing: 0.01
quality: default  # time.integrator sweeps, substeps 2 (solver/quality.py)
density: 1000.0
alpha: 0.5
materials:
  firm:
    density: 1200.0
    alpha: 0.05
  runny:
    density: 1000.0
    alpha: 0.95
    sph: {viscosity_rate: 5.0}
bodies:
  - {shape: box, center: [0.0, 0.0, 0.02], size: [0.4, 0.4, 0.04], material: runny}
  - {shape: sphere, center: [0.0, 0.0, 0.2], radius: 0.06, material: firm}
time:
  dt: 0.0166667
  # a fluid at full weight (alpha near 1, or no shape matching) needs the sound limit at 1/60 s steps
  adaptive: {cfl: 1.0, force: null, sound: 0.4}
  steps: 60  # 1 s
effects:
  gravity: {}
  sph: {sound_speed: 3.0, viscosity_rate: 52.6803}
  # the lag is the scene's, for every material: a long one keeps the firm ball round (at 0.1 s it flows flat,
  # 5 cm tall of 12, within the second); the runny puddle's alpha 0.95 leaves it little shape matching to feel
  shape_matching: {lag_time: 2.0, refresh_time: 0.01}
  boundary:
    box: {min: [-0.2, -0.2, 0.0], max: [0.2, 0.2, 0.6]}
    friction: 0.3
