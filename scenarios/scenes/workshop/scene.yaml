# A workshop that is not the paper's room: a high bench behind the robot and a low cart in
# front, each with a lidded bin (at 0.70 m and 0.50 m), the cupboard and the shelf elsewhere,
# and other objects (a brick, a mug, a carton, all primitives). Same robot and skills; nothing
# in the code names this scene. Poses in metres and degrees; sizes are full extents.
name: workshop
kind: pybullet
description: >-
  A workshop: a high bench with a brick, a mug, a carton and a lidded bin; a low cart with a
  lidded bin; a shelf and a cupboard with two drawers elsewhere. A box base with a Panda arm.
# what exploration treats specially in this scene's domain (scenarios/vocabulary.py)
vocabulary:
  position_type: position
  navigation_parameters: ["?current_pos", "?goal_pos"]
  reach_predicate: in-reach
  # OA, ONA, OFL and OD sample only place and move as key actions (completion adds the rest)
  denylist: [grasp, grasp-part, nav-at, nav-in-reach]
  # not measured when the robot observes: it knows reach from its own navigation, which in the
  # domain forgets every other reach (forall deletes, not verified in execution)
  volatile_predicates: [in-reach]
  discovery_predicates: ["on", "inside", "open", "clear"]
  # a goal (inside C O) is feasible only for an O whose box, as it stands, fits C's
  containment_predicate: inside
domain: domain.pddl
time_step: 0.004166666666666667
# pybullet's default; at 20 steps are 2.3x faster, but a run after restoreState no longer
# repeats the first exactly (at 30 neither), so determinism wins
solver_iterations: 50
gravity: -9.81

robot:
  base_size: [0.8, 0.7, 0.15]
  base_z: 0.04
  arm_mount: [0.2, 0.0, 0.35]
  start: [0.0, 0.0, 0.0]          # x, y, yaw (deg)
  start_joints: [0.0, -45.0, 0.0, -135.0, 0.0, 90.0, 45.0]
  finger_friction: 2.0

skills:
  joint_speed: 2.5                # rad/s of the fastest joint in joint-space moves
  cartesian_speed: 0.5            # m/s of the TCP in straight-line moves
  approach_distance: 0.10         # pre-grasp offset along the approach axis
  hover: 0.06                     # pre-place height above the place position
  entry_distance: 0.22            # a horizontal hand enters the hover pose from this far back
  max_descent: 0.12               # how far below the place position lowering may go
  max_lift: 0.16                  # a place position inside an obstacle is raised to clear it
  lift_step: 0.02                 # (the authors' arm stopped at the contact and released there)
  contact_force: 150.0            # N: contact stop while lowering (digest: 150 N)
  move_force: 250.0               # N: bound of move's force along its direction
  retreat: 0.08                   # back-off after releasing
  settle: 0.25                    # s of settling after a release
  finger_force: 20.0
  nav_radii: [0.4, 2.0, 0.05]     # first, last, step (digest §2.5)
  nav_angles: 10
  nav_position_min_dist: 0.2

predicates:
  at_max_distance: 1.0
  on_tolerance: 0.03
  in_hand_distance: 0.01
  empty_hand_opening: 0.005
  open_threshold: 0.05

objects:
  - name: bench
    model: table
    size: [1.2, 1.2, 0.70]
    pose: {xyz: [-2.8, 0.3, 0.0]}
    fixed: true
    friction: 1.0
    rgba: [0.45, 0.45, 0.5, 1.0]
  - name: cart
    model: table
    size: [0.9, 0.7, 0.50]
    pose: {xyz: [2.2, -2.0, 0.0]}
    fixed: true
    friction: 1.0
    rgba: [0.6, 0.35, 0.2, 1.0]
  - name: brick
    model: box
    size: [0.04, 0.04, 0.05]
    mass: 0.15
    pose: {xyz: [-2.4, 0.2, 0.73], rpy: [0, 0, 15]}
    friction: 1.0
    rgba: [0.75, 0.3, 0.15, 1.0]
    grasps:
      - {approach: top, offset: [0, 0, 0.0], symmetry: 90}
  - name: mug
    model: cylinder
    radius: 0.032
    height: 0.075
    mass: 0.25
    pose: {xyz: [-2.45, -0.05, 0.745]}
    friction: 1.0
    rgba: [0.95, 0.85, 0.2, 1.0]
    grasps:
      - {approach: top, offset: [0, 0, 0.02], symmetry: 90}
      - {approach: side, offset: [0, 0, 0.02], symmetry: 45}
  - name: carton
    model: box
    size: [0.035, 0.035, 0.13]
    mass: 0.2
    pose: {xyz: [-2.5, -0.22, 0.77], rpy: [0, 0, 10]}
    friction: 1.0
    rgba: [0.2, 0.6, 0.6, 1.0]
    grasps:
      - {approach: top, offset: [0, 0, 0.05], symmetry: 90}
      - {approach: side, offset: [0, 0, 0.025], symmetry: 90}
  - name: bin1
    model: container
    size: [0.3, 0.2, 0.1]
    wall: 0.01
    pose: {xyz: [2.2, -2.15, 0.50]}
    fixed: true
    rgba: [0.3, 0.7, 0.3, 1.0]
  - name: lid1
    model: lid
    size: [0.34, 0.24, 0.02]
    wall: 0.01
    mass: 1.2
    handle: {radius: 0.01, length: 0.12, height: 0.04}
    pose: {xyz: [2.2, -2.15, 0.615]}
    friction: 1.0
    rgba: [0.25, 0.55, 0.25, 1.0]
    grasps:
      - {approach: top, offset: [0, 0, 0.04], symmetry: 180}
  - name: bin2
    model: container
    size: [0.3, 0.2, 0.1]
    wall: 0.01
    pose: {xyz: [-2.65, 0.65, 0.70]}
    fixed: true
    rgba: [0.3, 0.3, 0.75, 1.0]
  - name: lid2
    model: lid
    size: [0.34, 0.24, 0.02]
    wall: 0.01
    mass: 1.2
    handle: {radius: 0.01, length: 0.12, height: 0.04}
    pose: {xyz: [-2.65, 0.65, 0.815]}
    friction: 1.0
    rgba: [0.25, 0.25, 0.6, 1.0]
    grasps:
      - {approach: top, offset: [0, 0, 0.04], symmetry: 180}
  - name: shelf
    model: shelf
    size: [1.23, 0.25, 1.4]
    wall: 0.03
    boards: 6
    board_spacing: 0.274
    pose: {xyz: [-1.5, -2.2, 0.0]}
    fixed: true
    nav_angle: 90
    nav_min_dist: 0.5
    rgba: [0.6, 0.5, 0.4, 1.0]
  - name: cupboard
    model: cupboard
    size: [0.6, 0.42, 0.66]
    wall: 0.02
    pose: {xyz: [1.8, 2.2, 0.0]}
    fixed: true
    nav_angle: 270
    nav_min_dist: 0.6
    rgba: [0.7, 0.7, 0.65, 1.0]
    drawers:
      - name: drawer1
        bottom: 0.36
        height: 0.25
        travel: 0.3
        damping: 8.0
        friction: 2.0
        nav_angle: 270
        nav_min_dist: 0.1
        grasps:
          - {approach: top, offset: [0, 0, 0], symmetry: 180}
      - name: drawer2
        bottom: 0.04
        height: 0.27
        travel: 0.3
        handle_x: 0.17
        damping: 8.0
        friction: 2.0
        nav_angle: 270
        nav_min_dist: 0.1
        grasps:
          - {approach: top, offset: [0, 0, 0], symmetry: 180}

# Initial-state variants: pose overrides, applied before settling.
variants:
  brick-in-bin1:
    description: the brick inside bin1 under lid1
    poses:
      brick: {xyz: [2.2, -2.15, 0.56]}
