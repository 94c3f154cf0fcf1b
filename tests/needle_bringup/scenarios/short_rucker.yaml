# Test scenario: a shallow Rucker phantom target (30 mm deep), boundary-layer SMC, EM feedback.
/**:
  ros__parameters:
    use_sim_time: true
    control_period_s: 0.01
    frame_period_s: 0.01
    seed: 0
needle_plant:
  ros__parameters:
    tissue: rucker_phantom
    curvature_per_m: 0.0
    inhomogeneity: 0.05
needle_tracker:
  ros__parameters:
    feedback: em
    curvature_estimate_per_m: 7.8125
needle_planner:
  ros__parameters:
    path: none
    target_m: [0.002, -0.001, 0.03]
    target_curvature_per_m: 7.8125
needle_controller:
  ros__parameters:
    controller_type: rucker_smc
    rucker_smc:
      lambda1_mps: 0.005
      lambda2_radps: 6.283185307179586
      epsilon_rad: 0.17453292519943295
needle_run:
  ros__parameters:
    description: 'test: Rucker phantom, target [2, -1, 30] mm, EM feedback'
    nodes: [needle_planner, needle_controller, needle_tracker, needle_plant]
    seed: 0
    pacing: max
    end:
      depth_m: 0.0
      time_limit_s: 20.0
      controller_done: true
