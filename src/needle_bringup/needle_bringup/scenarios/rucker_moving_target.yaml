# Rucker Table III, case 1: phantom target moved 9.1 mm during insertion (assumed ramp-hold motion), SMC, EM feedback
# ROS 2 params file: the node sections work with `--params-file` on a real ROS 2 machine too.
/**:
  ros__parameters:
    use_sim_time: true
    control_period_s: 0.01
    frame_period_s: 0.01         # EM tracker sampled every control tick (as the study)
    seed: 0
needle_plant:
  ros__parameters:
    tissue: rucker_phantom
    curvature_per_m: 0.0          # 0: the preset's fitted value (7.8125 1/m)
    inhomogeneity: 0.05
    tissue_motion: table3_case1
needle_tracker:
  ros__parameters:
    feedback: em                 # 5-DOF EM tracker + UKF, Rucker's sensing
    curvature_estimate_per_m: 7.8125   # Rucker IX-A: the UKF's curvature is the fitted one
needle_planner:
  ros__parameters:
    path: none
    target_m: [0.0, 0.01, 0.085]
    target_curvature_per_m: 7.8125   # torus reachability check (Rucker eq. 6)
    target_motion: table3_case1
    target_update_period_s: 0.01
needle_controller:
  ros__parameters:
    controller_type: rucker_smc
    # Rucker Sec. IX-A / studies/rucker_targets.py: boundary-layer law (eq. 19),
    # lambda1 = 5 mm/s, lambda2 = 2 pi rad/s, epsilon = 10 deg.
    rucker_smc:
      lambda1_mps: 0.005
      lambda2_radps: 6.283185307179586
      epsilon_rad: 0.17453292519943295
needle_run:
  ros__parameters:
    description: 'Rucker Table III, case 1: phantom target moved 9.1 mm during insertion (assumed ramp-hold motion), SMC, EM feedback'
    nodes: [needle_planner, needle_controller, needle_tracker, needle_plant]
    seed: 0
    pacing: max
    end:
      depth_m: 0.0               # the law ends the insertion (e_z <= 0)
      time_limit_s: 51.0         # 3 x depth / lambda1, as the study
      controller_done: true
    paper:
      source: 'Rucker et al. T-RO 2013, Table III (target displacement by tissue deformation), trial 1'
      target_displacement_mm: 9.1
      tip_error_mm: 1.4
      note: 'the paper gives no nominal target; [0, 10, 85] mm is assumed, as in studies/rucker_targets.py'
