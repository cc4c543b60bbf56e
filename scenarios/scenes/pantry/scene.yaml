name: pantry
kind: pddl
description: >-
  A pantry shelf with lidded containers and items, physics-free. The robot's initial domain has
  a broken put-in skill model: it does not know that putting an item into an open container
  leaves the item inside it, so a goal like (inside container1 cube1) needs exploration.
truth: truth.pddl
problem: problem.pddl
initial_domain: initial.pddl
vocabulary:
  discovery_predicates: [inside, covering, closed]
