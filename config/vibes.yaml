# ROS 2 parameter file shared by the vibes_ros nodes and `vibes process`.
# vibes_tracker: every estimation parameter (vibes_ros/core/params.py documents each one).
vibes_tracker:
  ros__parameters:
    width: 0            # sensor size; 0 = taken from the data
    height: 0
    haste:
      patch_size: 31
      window_size: 193
      rotation_deg: 4.0
      template_update: 0.1
      hysteresis: 0.05
      sample_interval_us: 500
    seeding:
      num_trackers: 8
      seed_events: 200000
      seed_after_s: 0.05
      min_separation: 48
      grid_columns: 4
      grid_rows: 3
      border: 24
      min_score: 0.001
      min_relative_score: 0.02
      lost_after_us: 200000
      max_drift_px: 0.0
      min_quality: 0.3
      seeds: []
    init:
      window_s: 0.25
      min_samples: 100
      omega_min: 30.0
      omega_max: 1000.0
      modes_per_bin: 4
      peak_ratio: 8.0
      search_harmonics: 4
      min_amplitude_px: 0.2
      recheck_s: 0.5
      jump_rad_s: 3.0
      background: true
      eps: 1.0e-9
      refine_events: 20000
      refine_window_s: 0.05
      refine_interval_s: 0.5
      recovery_window_s: 0.1
      event_rate: true
      replay_delay_s: 0.0
    ekf:
      p0_theta: 0.01
      p0_omega: 1.0
      p0_ab: 0.01
      p0_c: 0.1
      q_theta: 0.0001
      q_omega: 0.1
      q_ab: 0.001
      q_c: 20.0
      r: 0.1
      gate: 3.0
      harmonics: 3
      r_plane: 0.0001
      divergence_window_s: 0.02
      divergence_rejected: 0.5
    compensation:
      amplitude_mode: global
      grid_cell: 16
      undistort: false
      checked: true           # recordings (vibes process, eval, benchmarks): each 10 ms of output
                              # goes out compensated only where sharper than its input, else as it
                              # came (10 ms + one batch later); the live graph does not check
      fx: 1047.56
      fy: 1047.56
      cx: 641.74
      cy: 366.11
      distortion: [-0.4353, 0.1981, 0.00103, -0.00042, 0.0]
    depth:
      enable: true
      tile_px: 24
      window_s: 0.1
      period_s: 1.0

# Node sections (vibes_ros/nodes/*; `vibes param list NODE` shows ranges and which are live).
vibes_ingest:
  ros__parameters:
    source: sim               # driver | dvs | raw | bag | sim
    topic: /event_camera/events
    path: ''                  # a .raw file or a bag (raw, bag)
    resolution: ''            # WxH overriding the size a file states (empty: as stated)
    frame_id: event_camera
    rate: 1.0                 # replay speed of files / simulator (0: as fast as possible)
    loop: false
    chunk_bytes: 65536
    sim_scene: checkerboard
    sim_seconds: 1.0
    sim_width: 346
    sim_height: 260
    sim_voltage: 2.0
    sim_follow_motor: true
    sim_frequency_hz: 0.0     # 0: from the motor model
    sim_amplitude_px: 0.0     # 0: from the motor and mount model
    sim_seed: 0
    sim_scene_motion: static
    exit_when_done: false
    wait_for_subscribers: 0
    start_delay_s: 0.0
    # at high event rates: 2.0e6 here, and vibes_tracker events_topic: /vibes/events_sampled
    sampled_rate: 0.0

vibes_motor:
  ros__parameters:
    backend: sim              # sim | topic (micro-ROS board) | sysfs_pwm
    enable: true
    voltage: 2.0
    max_voltage: 3.0
    frequency_hold: false
    target_frequency_hz: 45.0
    hold_gain: 0.002
    adaptive: false
    adaptive_off_rate: 2000000.0
    adaptive_on_rate: 200000.0
    adaptive_probe_period_s: 5.0
    adaptive_probe_s: 0.3
    state_rate_hz: 50.0
    command_topic: /vibes/motor/command
    pwm_chip: /sys/class/pwm/pwmchip0
    pwm_channel: 0
    pwm_period_ns: 50000
    supply_voltage: 5.0

vibes_compensator:
  ros__parameters:
    enable: true
    publish_cloud: false      # PointCloud2 copy on /vibes/compensated_cloud
    preview_rate_hz: 10.0
    preview_window_s: 0.02
    preview_column: -1
    preview_gain: 64

vibes_recorder:
  ros__parameters:
    output: vibes_out/recording
    topics: [/vibes/events, /vibes/compensated, /vibes/camera_info, /vibes/motion,
             /vibes/harmonics, /vibes/tracks, /vibes/depth, /vibes/motor/state,
             /diagnostics]
    queue_depth: 1000
    discovery_period: 0.2

vibes_player:
  ros__parameters:
    bag: ''
    rate: 1.0
    loop: false
    start_offset: 0.0
    reliability: reliable
    queue_depth: 1000
    wait_for_subscribers: 0
