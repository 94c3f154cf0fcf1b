needle_planner:
  ros__parameters: {path: straight, depth_m: 0.14, k_min_per_m: 2.4, use_sim_time: true}
needle_controller:
  ros__parameters:
    control_period_s: 0.01
    frame_period_s: 0.05
    controller_type: fallahi_pwm_smc
    fallahi_pwm_smc: {k_lo_per_m: 2.4, k_hi_per_m: 2.7, insertion_speed_mps: 0.002,
      alpha_star_rad: 0.2, beta_star_rad: 0.2, tan_gamma_abs: 1.0, omega_per_s: 0.1,
      eta_mps2: 0.0005, target_depth_m: 0.14}
    use_sim_time: true
needle_tracker:
  ros__parameters: {control_period_s: 0.01, frame_period_s: 0.05, seed: 0, width_px: 128,
    height_px: 128, feedback: ultrasound, orientation: false, debug_image: false,
    use_sim_time: true}
needle_imager:
  ros__parameters: {control_period_s: 0.01, frame_period_s: 0.05, seed: 0, width_px: 128,
    height_px: 128, use_sim_time: true}
needle_plant:
  ros__parameters: {control_period_s: 0.01, frame_period_s: 0.05, seed: 0, tissue: fallahi_tissue1,
    curvature_per_m: 0.0, inhomogeneity: 0.05, misalignment_sigma_rad: 0.008726646259971648,
    pacing: max, depth_end_m: 0.008, duration_s: 10.0, use_sim_time: true, autostart: false}
