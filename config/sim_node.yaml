# Parameters of sim_node: ros2 run slime_ros sim_node --ros-args --params-file config/sim_node.yaml
# (live: change with the standard parameter services; read-only ones are fixed at start-up)
slime_sim:
  ros__parameters:
    # Scene file (YAML) to simulate. Read-only. Default: the installed config/scenes/default.yaml.
    scene: config/scenes/default.yaml
    # The scene's quality preset in place of its own `quality` key: fast, default or accurate (the
    # time keys and control gains the scene leaves out; docs/performance.md gives each one's error and
    # cost); '' = the scene's. Read-only.
    quality: ''
    # PointCloud2 topic of the slime. Read-only.
    topic: points
    # visualization_msgs/Marker topic keyframes arrive on (reliable, transient_local). Read-only.
    keyframe_topic: keyframes
    # frame_id stamped on everything published. Live.
    frame_id: world
    # Clouds per simulated second, published on `topic` and recorded (MCAP and rerun): the first step
    # of each 1 / publish_rate. The solver keeps its own step; /clock, ~/rms, ~/kinetic_energy and
    # ~/status go out every step. 0 = a cloud every step. Live.
    publish_rate: 0.0
    # Equation 1 blend: 1 = fluid, 0 = elastic, in [0, 1]; -1 = the scene's alpha (setting -1 live
    # restores it). Live (both sph and shape_matching must run in the scene).
    alpha: -1.0
    # Keyframe method: direct, blend or reference; '' = the scene's. Live.
    control_method: ''
    # Blend beta (equation 3) in [0, 1]; -1 = the scene's. Live.
    control_beta: -1.0
    # Direct speed k in m/s (equation 2), in (0, 100]; -1 = the scene's. Live.
    control_speed: -1.0
    # Arrival liveliness in [0, 1] (0: exact and at rest; 1: equation 4 alone); -1 = the scene's. Live:
    # from the next step, the segment under way goes on; the running status shows the one in force.
    control_liveliness: -1.0
    # Simulated seconds per wall second (the step timer runs on the steady clock): 0 = as fast as
    # possible, else in [0.001, 100]. Live.
    real_time_factor: 1.0
    # Stop after this many steps; 0 = run until shut down. Live.
    max_steps: 0
    # Keyframe meshes, and every file they reference (glTF buffers, OBJ materials), are read only
    # below these directories, and only regular files (no URL is ever fetched). '.' is the working
    # directory at start (named in the `started` status); '/' and system directories are refused.
    # Read-only. Default: the package's config/meshes only.
    allowed_mesh_roots: [config/meshes]
    # Largest keyframe mesh accepted, in bytes, counting every file it references. Live.
    max_mesh_bytes: 50000000
    # CPU time a keyframe mesh may take to load and sample (or pair) in the mesh worker process, s;
    # a costlier one is stopped and rejected for its mesh. One that waited 10 times this in wall time
    # for the CPU (a loaded machine) is rejected for the machine's load, the figures in the reason. Live.
    max_mesh_seconds: 30.0
    # The step waits for a keyframe whose mesh (or pairing) is still in the worker once under half the time
    # it was sent ahead is left, at most max_mesh_seconds of wall time: simulated time stands still, the
    # worker gets the solver's cores, and on a loaded machine the run slows rather than refuses the
    # keyframe (a waiting_for_mesh status says so). false: its time passes and it is refused. Live.
    wait_for_meshes: true
    # Memory the mesh worker may take beyond its own (address space), MiB; a mesh that needs more is
    # rejected. Read-only.
    max_mesh_memory_mb: 1024
    # Keyframes ahead (scheduled, not yet reached) or loading at once; a marker beyond it is rejected
    # ("too many pending keyframes"); the ones reached count no more. Live.
    max_keyframes: 32
    # Keyframe markers the subscription holds before the node takes them (a burst larger than this,
    # arriving faster than the node takes them, can be dropped by the middleware). Read-only.
    keyframe_queue_depth: 1000
    # The geometry_msgs/PoseStamped topic each of the scene's colliders follows ({name}: its name in the
    # scene), in frame_id; a pose is reached over the next step, or at effects.colliders.command_speed and
    # command_turn_rate if it is further. Read-only.
    collider_pose_topic: colliders/{name}/pose
    # The geometry_msgs/TwistStamped topic each collider moves at, from the next step until its next pose or
    # twist. Read-only.
    collider_twist_topic: colliders/{name}/twist
    # Surfaces of the slime per simulated second on ~/surface (visualization_msgs/Marker TRIANGLE_LIST,
    # recorded; rerun draws it): -1 takes the scene's surface.rate (0, off, for a scene without a surface
    # block), 0 is off. Live; above 0 for a scene without a surface or camera block only from the start.
    surface_rate: -1.0
    # A camera file (config/cameras/*.yaml: pose, intrinsics, rate, noise) that gives the node a depth camera
    # publishing ~/camera/depth, camera_info, pose (and points); '' takes the scene's camera block, if it has
    # one. Read-only.
    camera_file: ''
    # The geometry_msgs/PoseStamped topic that moves the scene's depth camera (its optical frame, in
    # frame_id); a bad pose is refused with a camera_rejected status. Read-only.
    camera_pose_topic: camera/pose
    # Refuse at start a scene whose estimated memory (solver/footprint.py: particles x bytes per
    # particle + the process) is over this, e.g. 8G or 500M; '' = the memory the machine has
    # available at start. The estimate is in the started status. Read-only.
    max_memory: ''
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
