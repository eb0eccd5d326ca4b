# The secured corridor on several machines: `robot` listens on TLS port 7447 of every
# interface; the behavior hosts are TLS clients that connect to it by name. Make the
# certificates with robot's name and address in its certificate, e.g.
#
#   python deploy/secured/make_certs.py --out deploy/secured/certs \
#       --san robot=robot.local,192.168.1.20 robot nav nav2 vision --usrpwd
#
# then on each machine `distarch host deploy/secured/corridor-machines.yaml --host NAME`.
# With --usrpwd each host also logs in (user = host name, its certs/<host>.password);
# robot checks the logins against certs/users.txt.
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
    usrpwd:
      dictionary: certs/users.txt
      password: certs/{host}.password
hosts:
  - name: robot
    devices: {type: corridor}
    mutexes: [motor, camera]
    zenoh: {listen: ["tls/0.0.0.0:7447"]}
  - name: nav
    zenoh: {mode: client, connect: ["tls/robot.local:7447"]}
    goals:
      - name: visit_red
        condition: {type: corridor_at, params: {x: -5.0}}
        latch: true
        behavior: {type: corridor_go_to, params: {target: -5.0}}
        behavior_name: go_to_red
  - name: nav2
    zenoh: {mode: client, connect: ["tls/robot.local:7447"]}
    goals:
      - name: visit_blue
        condition: {type: corridor_at, params: {x: 3.0}}
        latch: true
        behavior: {type: corridor_go_to, params: {target: 3.0}}
        behavior_name: go_to_blue
  - name: vision
    zenoh: {mode: client, connect: ["tls/robot.local:7447"]}
    goals:
      - name: sweep
        behavior: {type: corridor_sweep}
        behavior_name: sweep_camera
