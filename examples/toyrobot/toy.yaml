# The toy robot (a third-party device set, registered by entry point as `toy`) drives to
# a dock: `pip install -e examples/toyrobot`, then `distarch run examples/toyrobot/toy.yaml`.
name: toy
cycle: {mode: lockstep, step: 0.1, max_cycles: 300, until: goals_met}
hosts:
  - name: robot
    devices: {type: toy, params: {x: 0.0, y: 0.0, yaw: 0.0}}
    mutexes: [motor]
  - name: nav
    goals:
      - name: visit_dock
        factory: {type: visit_target, params: {target: dock, x: 2.0, y: 1.0, with_wander: false}}
