# The corridor robot of `distarch demo`, spread over four hosts: stub devices and
# both mutexes on `robot`, the two navigation goals on `nav` and `nav2`, the camera
# sweep on `vision`. No simulator needed: the smallest distributed deployment.
name: corridor
cycle:
  mode: lockstep
  step: 0.5
  max_cycles: 200
  until: goals_met
hosts:
  - name: robot
    devices: {type: corridor}
    mutexes: [motor, camera]
  - name: nav
    goals:
      - name: visit_red
        condition: {type: corridor_at, params: {x: -5.0}}
        latch: true
        behavior: {type: corridor_go_to, params: {target: -5.0}}
        behavior_name: go_to_red
  - name: nav2
    goals:
      - name: visit_blue
        condition: {type: corridor_at, params: {x: 3.0}}
        latch: true
        behavior: {type: corridor_go_to, params: {target: 3.0}}
        behavior_name: go_to_blue
  - name: vision
    goals:
      - name: sweep
        behavior: {type: corridor_sweep}
        behavior_name: sweep_camera
