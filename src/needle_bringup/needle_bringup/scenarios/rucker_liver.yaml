# Rucker Table II, target 1 [0, 0, 100] mm in ex vivo liver (R = 40 cm), boundary-layer SMC, EM feedback
# ROS 2 params file: the node sections work with `--params-file` on a real ROS 2 machine too.
/**:
  ros__parameters:
    use_sim_time: true
    control_period_s: 0.01
    frame_period_s: 0.01         # EM tracker sampled every control tick (as the study)
    seed: 0
needle_plant:
  ros__parameters:
    tissue: rucker_liver
    curvature_per_m: 0.0          # 0: the preset's fitted value (2.5 1/m)
    inhomogeneity: 0.05
needle_tracker:
  ros__parameters:
    feedback: em                 # 5-DOF EM tracker + UKF, Rucker's sensing
    curvature_estimate_per_m: 2.5   # Rucker IX-A: the UKF's curvature is the fitted one
needle_planner:
  ros__parameters:
    path: none
    target_m: [0.0, 0.0, 0.1]
    target_curvature_per_m: 2.5   # torus reachability check (Rucker eq. 6)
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
    description: 'Rucker Table II, target 1 [0, 0, 100] mm in ex vivo liver (R = 40 cm), boundary-layer SMC, EM feedback'
    nodes: [needle_planner, needle_controller, needle_tracker, needle_plant]
    seed: 0
    pacing: max
    end:
      depth_m: 0.0               # the law ends the insertion (e_z <= 0)
      time_limit_s: 60.0         # 3 x depth / lambda1, as the study
      controller_done: true
    paper:
      source: 'Rucker et al. T-RO 2013, Table II (ex vivo bovine liver), target 1 [0, 0, 100] mm'
      target_mm: [0.0, 0.0, 100.0]
      tip_error_mm: 0.4
      mean_tip_error_mm: 0.40    # over the five targets of Table II
