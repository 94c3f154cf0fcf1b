# Test scenario: the Rucker eq. (24) helix (time-parametrised path), first 5 s.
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
    description: 'test: Rucker eq. (24) helix, first 5 s'
    nodes: [needle_planner, needle_controller, needle_tracker, needle_plant]
    seed: 0
    pacing: max
    end:
      depth_m: 0.0
      time_limit_s: 5.0
      controller_done: true
    paper:
      source: 'Rucker et al. T-RO 2013, Sec. IX-C, eq. (24) phantom trajectory'
      max_path_curvature_fraction: 0.46
