# The corridor deployment (deploy/corridor.yaml) with Zenoh's own security on:
# TLS with mutual authentication (the CA and each host's certificate in certs/),
# plain tcp refused, behavior hosts as TLS clients of `robot` (the only host that
# listens), and robot carrying the access-control policy generated from the layout.
#
#   python deploy/secured/make_certs.py --out deploy/secured/certs robot nav nav2 vision
#   distarch run deploy/secured/corridor.yaml
#
# Under `distarch run` every host gets a loopback port: robot listens on tls/127.0.0.1:PORT
# and nav, nav2 and vision connect to it as clients. On several machines, give the
# endpoints (see corridor-machines.yaml) and copy to each machine only certs/ca.pem and
# its own <host>.pem and <host>.key.
name: corridor
cycle:
  mode: lockstep
  step: 0.5
  max_cycles: 200
  until: goals_met
zenoh:
  security:
    root_ca: certs/ca.pem
    certificate: certs/{host}.pem
    private_key: certs/{host}.key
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
