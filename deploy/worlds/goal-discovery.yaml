# Experiment C of the paper (section IV): the world of two-targets.yaml plus a solid green
# cylinder that the camera discovers on the way to blue. KEEP THE REST IDENTICAL to
# two-targets.yaml (a test checks it).
#
# Where green stands, and why. The paper: "Once the robot is in range of the green
# object it centers itself on the target before moving on to the next goal. After the
# green goal has been completed, the blue goal is closer to the robot" -- green is near
# the robot's way to blue, so that facing it leaves blue closer AND roughly ahead.
# Green is at (4.2, 7.0): beyond the top end of W1 and a little north of the way from
# there to blue. It is out of the discovery range (3 m) at the start; the robot sees it
# within 3 m (over the top end of W1) as it drives up W1's west side, turns left of blue
# to face it, then turns back right to blue: a turn that never sweeps the heading across
# red's bearing (red lies to the south-east, on the other side of blue).
#
# Green used to stand at (4, 4.5), south-east of W1's top. Facing it from there pointed
# the robot south, past red's bearing; turning back toward blue the heading crossed
# red's bearing, where red's yaw distance is 0. With two go-tos the yaw ratio of the
# better-aligned one is 0, so its yaw term is 1, as much as a whole distance term; blue's
# distance term (1 - 0.6/6.0 = 0.9) lost to red's yaw term and red was visited first.
# That is the equation doing what it says (red needed no turn), so the fix is the world
# the paper describes, not a change to the equation.
#
# From two-targets.yaml: two conflicting goals, visit red and
# visit blue. Blue is closer to the start than red (4.5 m vs 7.8 m as the crow flies),
# and wall W1 stands across the straight line from the start to either target, so the
# robot must go around it (above: gap 2.2 m; below: gap 2.5 m). W2 lies across the
# straight line from blue to red; the box is clutter in the upper right corner.
#
#   y
#   8 +-----------------------------------------+
#     |                  green(4.2,7)           |
#     |              blue(5,6)        [box]     |
#   6 |        W1 |                             |
#     |           |                             |
#     |  start    |            W2 ------------  |   W2: y = 4.2, x 6 .. 8.5
#   4 |  (1,4)>   |                             |
#     |           |                             |
#     |           |                   red(8.5,2)|   W1: x = 3, y 2.5 .. 5.8
#   2 |                                         |
#     |                                         |
#   0 +-----------------------------------------+
#     0         2         4         6         8         10  x
name: goal-discovery
seed: 1
arena: {width: 10.0, height: 8.0, wall_thickness: 0.1}
walls:
  - {from: [3.0, 2.5], to: [3.0, 5.8], thickness: 0.1}   # W1, between the start and both targets
  - {from: [6.0, 4.2], to: [8.5, 4.2], thickness: 0.1}   # W2, between blue and red
boxes:
  - {center: [8.2, 6.6], size: [0.8, 0.8]}
targets:
  - {name: red, color: red, x: 8.5, y: 2.0, radius: 0.5}
  - {name: blue, color: blue, x: 5.0, y: 6.0, radius: 0.5}
objects:
  - {name: green, color: green, x: 4.2, y: 7.0, radius: 0.2}
robot: {x: 1.0, y: 4.0, yaw_deg: 0.0}
sensors:
  laser: {rays: 181, fov_deg: 180.0, range_max: 8.0}
  camera: {fov_deg: 60.0, blob_range: 5.0, pan_limit_deg: 90.0, pan_rate_deg: 90.0}
physics: {dt: 0.05, substeps: 5}
