# Rucker Fig. 3: trajectory tracking (Rucker eq. 22) along the shrinking spiral of eq. (23).
# Differences from `needle study rucker-trajectory`: the study runs the law every 0.1 ms with
# the paper's 1 deg boundary layer, whose gain inside the layer is (lambda2/lambda1)|u1|/epsilon
# ~ 1e4 1/s (|u1| ~ 0.15 m/s along the spiral). A node graph in lockstep does one message round
# trip per tick, so this scenario runs every 1 ms (25 000 ticks for the 25 s) and widens the
# layer to 10 deg (gain ~ 1.1e3 1/s, 1.1 per tick: a discrete loop needs < 2). The tracking
# error is therefore larger than the study's; the growth once k_d / k passes ~0.75 remains.
/**:
  ros__parameters:
    use_sim_time: true
    control_period_s: 0.001
    frame_period_s: 0.001
    seed: 0
needle_plant:
  ros__parameters:
    tissue: rucker_phantom
    curvature_per_m: 10.0         # the paper's simulation: k = 10 1/m
    inhomogeneity: 0.0
    ideal_robot: true             # kinematic simulation: inputs applied exactly
    depth_limit_m: 4.0            # the spiral runs ~3.7 m of arc in free space (the default 0.25 m
                                  # safety limit is for tissue)
needle_tracker:
  ros__parameters:
    feedback: ground_truth
needle_planner:
  ros__parameters:
    path: spiral
    k_min_per_m: 10.0
needle_controller:
  ros__parameters:
    controller_type: rucker_smc
    rucker_smc:
      lambda1_mps: 0.005
      lambda2_radps: 6.283185307179586
      epsilon_rad: 0.17453292519943295    # 10 deg (paper 1 deg; see the header)
      k_p_per_s: 0.5
needle_run:
  ros__parameters:
    description: 'Rucker Fig. 3: eq. (23) spiral tracking, k = 10 1/m, ideal robot, exact pose; 1 ms control and a 10 deg layer (paper/study: 0.1 ms, 1 deg)'
    nodes: [needle_planner, needle_controller, needle_tracker, needle_plant]
    seed: 0
    pacing: max
    end:
      depth_m: 0.0
      time_limit_s: 25.0
      controller_done: true
    paper:
      source: 'Rucker et al. T-RO 2013, Sec. VIII / Fig. 3 (simulation)'
      initial_misalignment_deg: 4.6
      curvature_fraction_at_error_growth: 0.75
