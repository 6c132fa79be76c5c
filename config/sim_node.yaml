# Parameters of sim_node: ros2 run slime_ros sim_node --ros-args --params-file config/sim_node.yaml
# (live: change with the standard parameter services; read-only ones are fixed at start-up)
slime_sim:
  ros__parameters:
    # Scene file (YAML) to simulate. Read-only. Default: the installed config/scenes/default.yaml.
    scene: config/scenes/default.yaml
    # PointCloud2 topic of the slime. Read-only.
    topic: points
    # visualization_msgs/Marker topic keyframes arrive on (reliable, transient_local). Read-only.
    keyframe_topic: keyframes
    # frame_id stamped on everything published. Live.
    frame_id: world
    # Equation 1 blend: 1 = fluid, 0 = elastic; -1 keeps the scene's alpha. Live (both sph and
    # shape_matching must run in the scene).
    alpha: -1.0
    # Keyframe method: direct, blend or reference; '' keeps the scene's. Live.
    control_method: ''
    # Blend beta (equation 3), -1 keeps the scene's. Live.
    control_beta: -1.0
    # Direct speed k in m/s (equation 2), -1 keeps the scene's. Live.
    control_speed: -1.0
    # Simulated seconds per wall second (the step timer runs on the steady clock); 0 = as fast as
    # possible. Live.
    real_time_factor: 1.0
    # Stop after this many steps; 0 = run until shut down. Live.
    max_steps: 0
    # Keyframe meshes are read only below these directories (no URL is ever fetched). Read-only.
    # Default: the package's config/meshes and the current directory.
    allowed_mesh_roots: [config/meshes]
    # Largest keyframe mesh file accepted, in bytes. Live.
    max_mesh_bytes: 50000000
    # Publish a status line (JSON on ~/status) every this many steps. Live.
    status_every: 50
    # Write a JSON summary (steps, keyframes accepted, rejected and reached) here at shutdown;
    # '' = none. Read-only.
    summary_path: ''
    # Record every published topic (points, /clock, rms, kinetic_energy, status, keyframe points) and
    # every keyframe marker received to this MCAP file, from the same serialized bytes that are
    # published; '' = off. Read-only.
    record_mcap: ''
    # MCAP chunk compression: zstd, lz4 or none. Read-only.
    record_compression: zstd
    # MCAP chunk size in uncompressed bytes. Each finished chunk goes to the OS at once, so a crash
    # (even SIGKILL) loses at most the chunk being filled: at most 5 steps at 10k particles with 1 MiB.
    # Read-only.
    record_chunk_bytes: 1048576
    # Record the slime (coloured by speed), keyframe particles and mesh, RMS and kinetic energy to
    # this rerun .rrd file; '' = off. Read-only.
    record_rrd: ''
