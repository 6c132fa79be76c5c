# A depth camera in front of the default scene's slime, a little above it, looking at the middle of the
# floor where the ball lands and spreads into the star: 320 x 240, a 60 degree field of view, 5 images
# per simulated second, noise like a Kinect v1's (sigma 0.4 mm + 1.5 mm per m^2 of depth: Nguyen et al.
# 2012's 1.2 mm + 1.9 mm (z - 0.4 m)^2 fitted within 8% over 1-3 m; 1% of the pixels dropped). sim_node: -p camera_file:=config/cameras/front.yaml; slime-sim: --camera FILE.
position: [0.0, -0.45, 0.25]
look_at: [0.0, 0.0, 0.02]
width: 320
height: 240
fx: 277.0
fy: 277.0
near: 0.05
far: 3.0
rate: 5.0
points: true
noise: {sigma: 0.0004, per_metre2: 0.0015, dropout: 0.01, seed: 1}
