# Test scenario (realtime): straight path AND a target, EM feedback (full pose), Fallahi's law
# first, so `ros2 param set /needle_controller controller_type rucker_smc` has what it needs.
/**:
  ros__parameters:
    use_sim_time: true
    control_period_s: 0.01
    frame_period_s: 0.05
    seed: 0
needle_plant:
  ros__parameters:
    tissue: fallahi_tissue1
needle_tracker:
  ros__parameters:
    feedback: em
    curvature_estimate_per_m: 2.55
needle_planner:
  ros__parameters:
    path: straight
    depth_m: 0.14
    target_m: [0.0, 0.0, 0.1]
    target_curvature_per_m: 2.4
needle_controller:
  ros__parameters:
    controller_type: fallahi_pwm_smc
    watchdog_timeout_s: 0.5
needle_run:
  ros__parameters:
    description: 'test: realtime, switchable law, EM feedback'
    nodes: [needle_planner, needle_controller, needle_tracker, needle_plant]
    seed: 0
    pacing: realtime
    realtime_factor: 1.0
    end:
      depth_m: 0.1
      time_limit_s: 60.0
      controller_done: false
