# Experiment B of the paper (section IV-B): as experiment A (visit-two-targets.yaml),
# but red has a much smaller "time to start" (5 s against blue's 60 s). Blue is still
# closer, but red's time term (its ratio to blue's falls to 0 at t = 5 s, a whole term
# of 1) outweighs blue's distance advantage. Expected: red first, then blue.
#
# Hosts, as the paper spreads the architecture over processors ("a programmer could
# divide separate behavior chains ... amongst any number of processors"; the mutex
# lives where its actuator is):
#
#   sim     the simulator: the world's devices, the motor/camera/gripper mutexes and
#           their actuators, and the clock;
#   nav     the navigation goals: visit blue, visit red, each a go-to with its smart
#           wander prerequisite ("clear of obstacles" toward the same target);
#   vision  the camera: sweep until a target (blue or red) is in view, then keep it
#           centred; it runs on the camera mutex beside the motor's auction.
#
# `distarch check deploy/time-critical.yaml` prints the goal trees the factories
# build; `distarch run deploy/time-critical.yaml` runs every host as a process.
name: time-critical
world: worlds/two-targets.yaml
cycle: {mode: lockstep, step: 0.1, max_cycles: 900, until: goals_met}
hosts:
  - name: sim
    simulator: true
    mutexes: [motor, camera, gripper]
  - name: nav
    goals:
      - name: visit_blue
        factory: {type: visit_target, params: {target: blue, x: 5.0, y: 6.0}}
      - name: visit_red
        factory: {type: visit_target, params: {target: red, x: 8.5, y: 2.0, time_to_start: 5.0}}
  - name: vision
    goals:
      - name: track_targets
        factory: {type: camera_tracking, params: {colors: [blue, red], label: targets}}
