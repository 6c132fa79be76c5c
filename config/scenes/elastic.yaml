# A purely elastic body (shape matching to the rest shape): a box dropped on a
# floor bounces and keeps its shape.
name: elastic drop
spacing: 0.01
bodies:
  - shape: box
    center: [0.0, 0.0, 0.25]
    size: [0.2, 0.2, 0.2]
time:
  dt: 0.002
  steps: 500
effects:
  gravity: {}
  shape_matching:
    response_time: 0.0   # the whole way to the goal each substep, at the damping's share
    damping_time: 0.00896284
    reference: rest
  boundary:
    box: {min: [-0.6, -0.6, 0.0], max: [0.6, 0.6, 1.0]}
    friction: 0.5
    restitution: 0.3
