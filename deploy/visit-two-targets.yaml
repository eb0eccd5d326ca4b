# Experiment A of the paper (section IV-A): two conflicting goals, visit blue and visit
# red, on the simulator's two-targets world (blue closer to the start; wall W1 between
# the start and both targets). Expected: blue first, then red; a few motor switches at
# most, then it settles.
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
# `distarch check deploy/visit-two-targets.yaml` prints the goal trees the factories
# build; `distarch run deploy/visit-two-targets.yaml` runs every host as a process.
name: visit-two-targets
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
        factory: {type: visit_target, params: {target: red, x: 8.5, y: 2.0}}
  - name: vision
    goals:
      - name: track_targets
        factory: {type: camera_tracking, params: {colors: [blue, red], label: targets}}
