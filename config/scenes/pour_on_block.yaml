# Two materials (docs/materials.md): a fluid poured onto an elastic block. The fluid (no shape matching: SPH
# alone) comes as six blobs spawned 0.1 s apart above the block; it splashes on the block and runs off its
# sides, the block (its rest shape as the reference: purely elastic) is pressed down and springs back. Pairs
# across the two materials take the SPH pressure at full weight, whatever either alpha is.
name: fluid poured onto an elastic block
spacing: 0.01
quality: default
density: 1000.0
alpha: 0.5
materials:
  fluid:
    shape_matching: false
    sph: {viscosity_rate: 20.0}
  elastic:
    alpha: 0.2  # at 0 (no SPH pressure inside it) the block collapses under its own weight at these steps
    density: 1100.0
    shape_matching: {response_time: 0.0, damping_time: 0.00896284}  # config/scenes/elastic.yaml's
bodies:
  - {shape: box, center: [0.0, 0.0, 0.06], size: [0.12, 0.12, 0.12], material: elastic}
time:
  dt: 0.0166667
  # a fluid at full weight (alpha near 1, or no shape matching) needs the sound limit at 1/60 s steps
  adaptive: {cfl: 1.0, force: null, sound: 0.4}
  steps: 90  # 1.5 s
effects:
  gravity: {}
  sph: {sound_speed: 3.0, viscosity_rate: 52.6803}
  shape_matching: {reference: rest}
  boundary:
    box: {min: [-0.25, -0.25, 0.0], max: [0.25, 0.25, 0.6]}
    friction: 0.3
spawns:
  - {time: 0.0, body: {shape: box, center: [0.0, 0.0, 0.3], size: [0.06, 0.06, 0.06], material: fluid}}
  - {time: 0.1, body: {shape: box, center: [0.0, 0.0, 0.3], size: [0.06, 0.06, 0.06], material: fluid}}
  - {time: 0.2, body: {shape: box, center: [0.0, 0.0, 0.3], size: [0.06, 0.06, 0.06], material: fluid}}
  - {time: 0.3, body: {shape: box, center: [0.0, 0.0, 0.3], size: [0.06, 0.06, 0.06], material: fluid}}
  - {time: 0.4, body: {shape: box, center: [0.0, 0.0, 0.3], size: [0.06, 0.06, 0.06], material: fluid}}
  - {time: 0.5, body: {shape: box, center: [0.0, 0.0, 0.3], size: [0.06, 0.06, 0.06], material: fluid}}
