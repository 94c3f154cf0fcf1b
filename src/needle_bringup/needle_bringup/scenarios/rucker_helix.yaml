# Rucker Sec. IX-C: the expanding helix of eq. (24) in the phantom (w = 0.05 rad/s, 22 s),
# trajectory-tracking law (eq. 22) with k_p = 2 1/s, epsilon = 10 deg, robot stages in the loop.
# As `needle study rucker-trajectory` (helix part): control every 0.01 s, exact pose feedback;
# the difference is only that the graph runs it over topics.
/**:
  ros__parameters:
    use_sim_time: true
    control_period_s: 0.01
    frame_period_s: 0.01
    seed: 0
needle_plant:
  ros__parameters:
    tissue: rucker_phantom
    curvature_per_m: 0.0          # the preset's 7.8125 1/m
    inhomogeneity: 0.05
needle_tracker:
  ros__parameters:
    feedback: ground_truth
needle_planner:
  ros__parameters:
    path: helix
    helix: phantom
    k_min_per_m: 7.8125
needle_controller:
  ros__parameters:
    controller_type: rucker_smc
    rucker_smc:
      lambda1_mps: 0.005
      lambda2_radps: 6.283185307179586
      epsilon_rad: 0.17453292519943295   # 10 deg
      k_p_per_s: 2.0
needle_run:
  ros__parameters:
    description: 'Rucker eq. (24) helix in the phantom (w = 0.05 rad/s, 22 s), SMC eq. (22), robot in the loop, exact pose'
    nodes: [needle_planner, needle_controller, needle_tracker, needle_plant]
    seed: 0
    pacing: max
    end:
      depth_m: 0.0
      time_limit_s: 22.0
      controller_done: true
    paper:
      source: 'Rucker et al. T-RO 2013, Sec. IX-C, eq. (24) phantom trajectory'
      max_path_curvature_fraction: 0.46
