# Two materials (docs/materials.md): a light slime (500 kg/m^3) resting on a heavy one (1500 kg/m^3) in a
# box as wide as both. The multi-phase SPH density (each particle's number density times its own mass)
# reads both at their own rest density at the interface, so the light one floats on the heavy one instead
# of mixing into it (at most 2% of its particles below the interface, test/solver/test_materials.py).
name: light slime on a heavy one
spacing: 0.01
quality: default
density: 1000.0
alpha: 0.5
materials:
  heavy: {density: 1500.0, alpha: 0.6}
  light: {density: 500.0, alpha: 0.4}
bodies:
  - {shape: box, center: [0.0, 0.0, 0.03], size: [0.24, 0.24, 0.06], material: heavy}
  - {shape: box, center: [0.0, 0.0, 0.1], size: [0.24, 0.24, 0.06], material: light}
time:
  dt: 0.0166667
  # a fluid at full weight (alpha near 1, or no shape matching) needs the sound limit at 1/60 s steps
  adaptive: {cfl: 1.0, force: null, sound: 0.4}
  steps: 90  # 1.5 s
effects:
  gravity: {}
  sph: {sound_speed: 3.0, viscosity_rate: 52.6803}
  shape_matching: {lag_time: 0.1, refresh_time: 0.01}
  boundary:
    box: {min: [-0.12, -0.12, 0.0], max: [0.12, 0.12, 0.5]}
    friction: 0.3
