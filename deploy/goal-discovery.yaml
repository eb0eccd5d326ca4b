# Experiment C of the paper (section IV-C): as experiment A (visit-two-targets.yaml),
# plus "face any green object the camera sees", on the goal-discovery world (a green
# cylinder near the way to blue; see that file for why it stands where it does).
# Expected: the camera discovers green on the way, the robot turns to face it, then
# visits blue (now closer, roughly ahead), then red; the camera behaviors own the camera
# mutex all the while, beside the motor behaviors.
#
# Hosts, as the paper spreads the architecture over processors ("a programmer could
# divide separate behavior chains ... amongst any number of processors"; the mutex
# lives where its actuator is):
#
#   sim     the simulator: the world's devices, the motor/camera/gripper mutexes and
#           their actuators, and the clock;
#   nav     the navigation goals: visit blue, visit red, each a go-to with its smart
#           wander prerequisite ("clear of obstacles" toward the same target);
#   vision  the camera: sweep until green is in view, then keep it centred (on the
#           camera mutex, beside the motor's auction); and the discovery rule
#           "green seen within 3 m", which adds the user goal face_green (served by
#           center_on_green, a motor behavior) on this host.
#
# `distarch check deploy/goal-discovery.yaml` prints the goal trees the factories
# build; `distarch run deploy/goal-discovery.yaml` runs every host as a process.
name: goal-discovery
world: worlds/goal-discovery.yaml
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
      - name: track_green
        factory: {type: camera_tracking, params: {colors: green}}
    discovery:
      - name: green_seen
        type: color_seen
        params: {color: green, max_range: 3.0}
