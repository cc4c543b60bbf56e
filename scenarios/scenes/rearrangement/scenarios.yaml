# The paper's Table I (ids a..d2) plus `e`, the paper's running example with a drawer.
# goal: PDDL literals; variant: an initial-state variant of the scene (null: base scene);
# min_length / key_actions / prior / l_max as in the paper; demo: the OD demonstration
# (skills and partial parameters, named as the place/move action's parameters without '?').
# oracle: a full sequence of basic skills with concrete parameters that reaches the goal in
# simulation; `positions` are the named 3-D points it uses.
scene: rearrangement
scenarios:
  - id: a
    title: Cube on cupboard
    goal: "(on cupboard cube1)"
    initial: Cube lying on table
    variant: null
    min_length: 4
    key_actions: 1
    prior: null
    l_max: 4
    demo: {skills: [place], params: [{obj: cube1}]}
    positions: {p-cupboard: [0.0, 1.42, 0.70]}
    oracle:
      - [nav-in-reach, origin, cube1, grasp0, robot1]
      - [grasp, cube1, grasp0, robot1]
      - [nav-in-reach, cube1, p-cupboard, grasp0, robot1]
      - [place, cube1, p-cupboard, grasp0, robot1]
  - id: b
    title: Tall box inside shelf
    goal: "(inside shelf tall_box)"
    initial: Tall box standing on table
    variant: null
    min_length: 4
    key_actions: 1
    prior: null
    l_max: 4
    demo: {skills: [place], params: [{obj: tall_box}]}
    positions: {p-shelf: [0.0, -1.46, 0.688]}
    oracle:
      - [nav-in-reach, origin, tall_box, grasp1, robot1]
      - [grasp, tall_box, grasp1, robot1]
      - [nav-in-reach, tall_box, p-shelf, grasp0, robot1]
      - [place, tall_box, p-shelf, grasp1, robot1]
  - id: c1
    title: Cube inside container1
    goal: "(inside container1 cube1)"
    initial: Cube on table, container1 covered with lid
    variant: null
    min_length: 8
    key_actions: 2
    prior: null
    l_max: 4
    demo: {skills: [place, place], params: [{obj: lid1}, {obj: cube1}]}
    positions: {p-lid1: [3.0, -0.2, 0.70], p-c1: [3.5, -0.25, 0.675]}
    oracle:
      - [nav-in-reach, origin, lid1, grasp0, robot1]
      - [grasp, lid1, grasp0, robot1]
      - [nav-in-reach, lid1, p-lid1, grasp0, robot1]
      - [place, lid1, p-lid1, grasp0, robot1]
      - [nav-in-reach, p-lid1, cube1, grasp0, robot1]
      - [grasp, cube1, grasp0, robot1]
      - [nav-in-reach, cube1, p-c1, grasp0, robot1]
      - [place, cube1, p-c1, grasp0, robot1]
  - id: c2
    title: Duck inside container1
    goal: "(inside container1 duck)"
    initial: Duck on table, container1 covered with lid
    variant: null
    min_length: 8
    key_actions: 2
    prior: c1
    l_max: 4
    demo: {skills: [place, place], params: [{obj: lid1}, {obj: duck}]}
    positions: {p-lid1: [3.0, -0.2, 0.70], p-c1-duck: [3.5, -0.25, 0.69]}
    oracle:
      - [nav-in-reach, origin, lid1, grasp0, robot1]
      - [grasp, lid1, grasp0, robot1]
      - [nav-in-reach, lid1, p-lid1, grasp0, robot1]
      - [place, lid1, p-lid1, grasp0, robot1]
      - [nav-in-reach, p-lid1, duck, grasp0, robot1]
      - [grasp, duck, grasp0, robot1]
      - [nav-in-reach, duck, p-c1-duck, grasp0, robot1]
      - [place, duck, p-c1-duck, grasp0, robot1]
  - id: c3
    title: Cube inside container2
    goal: "(inside container2 cube1)"
    initial: Cube on table, container2 covered with lid
    variant: null
    min_length: 8
    key_actions: 2
    prior: c1
    l_max: 4
    demo: {skills: [place, place], params: [{obj: lid2}, {obj: cube1}]}
    positions: {p-lid2: [3.0, -0.2, 0.70], p-c2: [3.5, 0.25, 0.675]}
    oracle:
      - [nav-in-reach, origin, lid2, grasp0, robot1]
      - [grasp, lid2, grasp0, robot1]
      - [nav-in-reach, lid2, p-lid2, grasp0, robot1]
      - [place, lid2, p-lid2, grasp0, robot1]
      - [nav-in-reach, p-lid2, cube1, grasp0, robot1]
      - [grasp, cube1, grasp0, robot1]
      - [nav-in-reach, cube1, p-c2, grasp0, robot1]
      - [place, cube1, p-c2, grasp0, robot1]
  - id: c4
    title: Duck inside container2
    goal: "(inside container2 duck)"
    initial: Duck on table, container2 covered with lid
    variant: null
    min_length: 8
    key_actions: 2
    prior: c1
    l_max: 4
    demo: {skills: [place, place], params: [{obj: lid2}, {obj: duck}]}
    positions: {p-lid2: [3.0, -0.2, 0.70], p-c2-duck: [3.5, 0.25, 0.69]}
    oracle:
      - [nav-in-reach, origin, lid2, grasp0, robot1]
      - [grasp, lid2, grasp0, robot1]
      - [nav-in-reach, lid2, p-lid2, grasp0, robot1]
      - [place, lid2, p-lid2, grasp0, robot1]
      - [nav-in-reach, p-lid2, duck, grasp0, robot1]
      - [grasp, duck, grasp0, robot1]
      - [nav-in-reach, duck, p-c2-duck, grasp0, robot1]
      - [place, duck, p-c2-duck, grasp0, robot1]
  - id: d1
    title: Cube from container1 into container2
    goal: "(inside container2 cube1)"
    initial: Cube inside container1, both containers covered with lids
    variant: d-cube
    min_length: 12
    key_actions: 3
    prior: null
    l_max: 6
    demo: {skills: [place, place, place], params: [{obj: lid1}, {obj: lid2}, {obj: cube1}]}
    positions: {p-lid1: [3.0, -0.2, 0.70], p-lid2: [2.6, 0.2, 0.70], p-c2: [3.5, 0.25, 0.675]}
    oracle:
      - [nav-in-reach, origin, lid1, grasp0, robot1]
      - [grasp, lid1, grasp0, robot1]
      - [nav-in-reach, lid1, p-lid1, grasp0, robot1]
      - [place, lid1, p-lid1, grasp0, robot1]
      - [nav-in-reach, p-lid1, lid2, grasp0, robot1]
      - [grasp, lid2, grasp0, robot1]
      - [nav-in-reach, lid2, p-lid2, grasp0, robot1]
      - [place, lid2, p-lid2, grasp0, robot1]
      - [nav-in-reach, p-lid2, cube1, grasp0, robot1]
      - [grasp, cube1, grasp0, robot1]
      - [nav-in-reach, cube1, p-c2, grasp0, robot1]
      - [place, cube1, p-c2, grasp0, robot1]
  - id: d2
    title: Duck from container1 into container2
    goal: "(inside container2 duck)"
    initial: Duck inside container1, both containers covered with lids
    variant: d-duck
    min_length: 12
    key_actions: 3
    prior: d1
    l_max: 6
    demo: {skills: [place, place, place], params: [{obj: lid1}, {obj: lid2}, {obj: duck}]}
    positions: {p-lid1: [3.0, -0.2, 0.70], p-lid2: [2.6, 0.2, 0.70], p-c2-duck: [3.5, 0.25, 0.69]}
    oracle:
      - [nav-in-reach, origin, lid1, grasp0, robot1]
      - [grasp, lid1, grasp0, robot1]
      - [nav-in-reach, lid1, p-lid1, grasp0, robot1]
      - [place, lid1, p-lid1, grasp0, robot1]
      - [nav-in-reach, p-lid1, lid2, grasp0, robot1]
      - [grasp, lid2, grasp0, robot1]
      - [nav-in-reach, lid2, p-lid2, grasp0, robot1]
      - [place, lid2, p-lid2, grasp0, robot1]
      - [nav-in-reach, p-lid2, duck, grasp0, robot1]
      - [grasp, duck, grasp0, robot1]
      - [nav-in-reach, duck, p-c2-duck, grasp0, robot1]
      - [place, duck, p-c2-duck, grasp0, robot1]
  - id: e
    title: Cube inside a closed drawer
    goal: "(inside drawer1 cube1)"
    initial: Cube on table, the cupboard's drawers closed
    variant: null
    min_length: 7
    key_actions: 2
    prior: null
    l_max: 4
    demo: {skills: [move, place], params: [{obj: drawer1}, {obj: cube1}]}
    positions: {p-drawer1: [0.0, 1.13, 0.405]}
    oracle:
      - [nav-in-reach, origin, drawer1, grasp0, robot1]
      - [grasp-part, drawer1, grasp0, robot1]
      - step: [move, drawer1, grasp0, robot1]
        continuous: {"?direction": [0.0, -1.0, 0.0], "?distance": 0.28}
      - [nav-in-reach, drawer1, cube1, grasp0, robot1]
      - [grasp, cube1, grasp0, robot1]
      - [nav-in-reach, cube1, p-drawer1, grasp0, robot1]
      - [place, cube1, p-drawer1, grasp0, robot1]
