# The workshop's scenario table: goals like the paper's, in a room laid out otherwise, with
# other objects. Fields as in the rearrangement scene's table (docs/scenes.md).
scene: workshop
scenarios:
  - id: w1
    title: Brick on the cupboard
    goal: "(on cupboard brick)"
    initial: Brick on the bench behind the robot
    variant: null
    min_length: 4
    key_actions: 1
    prior: null
    l_max: 4
    demo: {skills: [place], params: [{obj: brick}]}
    positions: {p-cupboard: [1.8, 2.12, 0.71]}
    oracle:
      - [nav-in-reach, origin, brick, grasp0, robot1]
      - [grasp, brick, grasp0, robot1]
      - [nav-in-reach, brick, p-cupboard, grasp0, robot1]
      - [place, brick, p-cupboard, grasp0, robot1]
  - id: w2
    title: Carton inside the shelf
    goal: "(inside shelf carton)"
    initial: Carton standing on the bench
    variant: null
    min_length: 4
    key_actions: 1
    prior: null
    l_max: 4
    demo: {skills: [place], params: [{obj: carton}]}
    positions: {p-shelf: [-1.5, -2.16, 0.69]}
    oracle:
      - [nav-in-reach, origin, carton, grasp1, robot1]
      - [grasp, carton, grasp1, robot1]
      - [nav-in-reach, carton, p-shelf, grasp0, robot1]
      - [place, carton, p-shelf, grasp1, robot1]
  - id: w3
    title: Brick inside bin1 on the cart
    goal: "(inside bin1 brick)"
    initial: Brick on the bench, bin1 on the low cart covered with lid1
    variant: null
    min_length: 8
    key_actions: 2
    prior: null
    l_max: 4
    demo: {skills: [place, place], params: [{obj: lid1}, {obj: brick}]}
    positions: {p-lid1: [2.0, -1.83, 0.575], p-bin1: [2.2, -2.15, 0.56]}
    oracle:
      - [nav-in-reach, origin, lid1, grasp0, robot1]
      - [grasp, lid1, grasp0, robot1]
      - [nav-in-reach, lid1, p-lid1, grasp0, robot1]
      - [place, lid1, p-lid1, grasp0, robot1]
      - [nav-in-reach, p-lid1, brick, grasp0, robot1]
      - [grasp, brick, grasp0, robot1]
      - [nav-in-reach, brick, p-bin1, grasp0, robot1]
      - [place, brick, p-bin1, grasp0, robot1]
  - id: w4
    title: Mug inside bin2 on the bench
    goal: "(inside bin2 mug)"
    initial: Mug on the bench, bin2 on the bench covered with lid2
    variant: null
    min_length: 8
    key_actions: 2
    prior: null
    l_max: 4
    demo: {skills: [place, place], params: [{obj: lid2}, {obj: mug}]}
    positions: {p-lid2: [-2.9, 0.15, 0.775], p-bin2: [-2.65, 0.65, 0.775]}
    oracle:
      - [nav-in-reach, origin, lid2, grasp0, robot1]
      - [grasp, lid2, grasp0, robot1]
      - [nav-in-reach, lid2, p-lid2, grasp0, robot1]
      - [place, lid2, p-lid2, grasp0, robot1]
      - [nav-in-reach, p-lid2, mug, grasp0, robot1]
      - [grasp, mug, grasp0, robot1]
      - [nav-in-reach, mug, p-bin2, grasp0, robot1]
      - [place, mug, p-bin2, grasp0, robot1]
  - id: w5
    title: Brick inside a closed drawer
    goal: "(inside drawer1 brick)"
    initial: Brick on the bench, the cupboard's drawers closed
    variant: null
    min_length: 7
    key_actions: 2
    prior: null
    l_max: 4
    demo: {skills: [move, place], params: [{obj: drawer1}, {obj: brick}]}
    positions: {p-drawer1: [1.8, 1.83, 0.405]}
    oracle:
      - [nav-in-reach, origin, drawer1, grasp0, robot1]
      - [grasp-part, drawer1, grasp0, robot1]
      - step: [move, drawer1, grasp0, robot1]
        continuous: {"?direction": [0.0, -1.0, 0.0], "?distance": 0.28}
      - [nav-in-reach, drawer1, brick, grasp0, robot1]
      - [grasp, brick, grasp0, robot1]
      - [nav-in-reach, brick, p-drawer1, grasp0, robot1]
      - [place, brick, p-drawer1, grasp0, robot1]
  - id: w6
    title: Mug on the cart
    goal: "(on cart mug)"
    initial: Mug on the bench
    variant: null
    min_length: 4
    key_actions: 1
    prior: null
    l_max: 4
    demo: {skills: [place], params: [{obj: mug}]}
    positions: {p-cart: [2.5, -1.8, 0.575]}
    oracle:
      - [nav-in-reach, origin, mug, grasp0, robot1]
      - [grasp, mug, grasp0, robot1]
      - [nav-in-reach, mug, p-cart, grasp0, robot1]
      - [place, mug, p-cart, grasp0, robot1]
  - id: w7
    title: Brick from bin1 into bin2
    goal: "(inside bin2 brick)"
    initial: Brick inside bin1 under lid1, bin2 covered with lid2
    variant: brick-in-bin1
    min_length: 12
    key_actions: 3
    prior: w3
    l_max: 4
    demo: {skills: [place, place, place], params: [{obj: lid1}, {obj: lid2}, {obj: brick}]}
    positions: {p-lid1: [2.0, -1.83, 0.575], p-lid2: [-2.9, 0.15, 0.775], p-bin2-brick: [-2.65, 0.65, 0.76]}
    oracle:
      - [nav-in-reach, origin, lid1, grasp0, robot1]
      - [grasp, lid1, grasp0, robot1]
      - [nav-in-reach, lid1, p-lid1, grasp0, robot1]
      - [place, lid1, p-lid1, grasp0, robot1]
      - [nav-in-reach, p-lid1, lid2, grasp0, robot1]
      - [grasp, lid2, grasp0, robot1]
      - [nav-in-reach, lid2, p-lid2, grasp0, robot1]
      - [place, lid2, p-lid2, grasp0, robot1]
      - [nav-in-reach, p-lid2, brick, grasp0, robot1]
      - [grasp, brick, grasp0, robot1]
      - [nav-in-reach, brick, p-bin2-brick, grasp0, robot1]
      - [place, brick, p-bin2-brick, grasp0, robot1]
