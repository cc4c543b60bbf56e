; The robot's initial domain for the rearrangement scene: the four basic skills.
; As in the authors' code (digest §4.2), plus `move` and the predicate `open`.
; No basic action produces on, inside or open, so placement goals start as case C1.
; `move` moves a grasped part along a direction and distance, force bounded, then
; releases it; direction and distance are continuous parameters the planner never sees.
; Loose objects (item-loose) are carried and set down by `place`; parts of furniture
; (item-part: the drawers) are graspable but move only along their joint, by `move`.
; `clear`: nothing rests on the item; a grasp needs it (a lid lying on the cube in a covered
; container keeps the hand away), so a goal under a lid is a planning problem, not a surprise
; in execution. What `place` set down is clear (so `clear` is a fluent the robot can change,
; and what lifting a lid uncovers is learned as a side effect). Nothing rests on a position, so
; positions are clear; getting in reach of a grasp needs the item clear too (the hand cannot
; get at a duck under a lid, nor can navigation find where it could).
; The robot stands in one place at a time: `at` is where it last navigated to (`origin` at the
; start), and navigating ends being there and in reach of anything else (the `forall` deletes),
; so no plan reaches from a place it left. A drawer moved along its joint is no longer known to
; be in reach (its handle moved). The model may forget what still holds, never claim what
; does not: execution does not verify those deletes.
; A grasped part holds the robot where it stands (the hand is hooked to the furniture): a part
; is grasped by `grasp-part` (the same grasp skill), which adds `holding-part`; `move`
; releases it; navigating needs the hand free of parts. One grasp action per kind of item,
; since the fragment has no conditional effects.
(define (domain rearrangement)
  (:requirements :strips :typing :negative-preconditions :conditional-effects)
  (:types
    robot navgoal grasp_id - object
    position item - navgoal
    item-graspable - item
    item-loose item-part - item-graspable)
  (:constants
    robot1 - robot
    origin - position
    grasp0 grasp1 - grasp_id)
  (:predicates
    (empty-hand ?rob - robot)
    (in-hand ?obj - item ?rob - robot)
    (in-reach ?target - navgoal ?rob - robot)
    (at ?target - navgoal ?rob - robot)
    (inside ?container - item ?contained - item)
    (on ?supporting - item ?supported - item)
    (open ?obj - item)
    (clear ?obj - navgoal)
    (has-grasp ?obj - navgoal ?gid - grasp_id)
    (grasped-with ?obj - item ?gid - grasp_id ?rob - robot)
    (holding-part ?rob - robot))
  (:action grasp
    :parameters (?obj - item-loose ?gid - grasp_id ?rob - robot)
    :precondition (and (in-reach ?obj ?rob) (empty-hand ?rob) (has-grasp ?obj ?gid)
                       (clear ?obj))
    :effect (and (not (empty-hand ?rob)) (in-hand ?obj ?rob) (grasped-with ?obj ?gid ?rob)))
  (:action grasp-part
    :parameters (?obj - item-part ?gid - grasp_id ?rob - robot)
    :precondition (and (in-reach ?obj ?rob) (empty-hand ?rob) (has-grasp ?obj ?gid)
                       (clear ?obj))
    :effect (and (not (empty-hand ?rob)) (in-hand ?obj ?rob) (grasped-with ?obj ?gid ?rob)
                 (holding-part ?rob)))
  (:action nav-in-reach
    :parameters (?current_pos - navgoal ?goal_pos - navgoal ?gid - grasp_id ?rob - robot)
    :precondition (and (at ?current_pos ?rob) (has-grasp ?goal_pos ?gid) (clear ?goal_pos)
                       (not (holding-part ?rob)))
    :effect (and (forall (?any - navgoal) (not (in-reach ?any ?rob)))
                 (forall (?any - navgoal) (not (at ?any ?rob)))
                 (in-reach ?goal_pos ?rob) (at ?goal_pos ?rob)))
  (:action nav-at
    :parameters (?current_pos - navgoal ?goal_pos - navgoal ?rob - robot)
    :precondition (and (at ?current_pos ?rob) (not (holding-part ?rob)))
    :effect (and (forall (?any - navgoal) (not (in-reach ?any ?rob)))
                 (forall (?any - navgoal) (not (at ?any ?rob)))
                 (at ?goal_pos ?rob)))
  (:action place
    :parameters (?obj - item-loose ?pos - position ?gid - grasp_id ?rob - robot)
    :precondition (and (in-reach ?pos ?rob) (not (empty-hand ?rob)) (in-hand ?obj ?rob)
                       (grasped-with ?obj ?gid ?rob))
    :effect (and (empty-hand ?rob) (not (in-hand ?obj ?rob))
                 (not (grasped-with ?obj ?gid ?rob)) (clear ?obj)))
  (:action move
    :parameters (?obj - item-part ?gid - grasp_id ?rob - robot)
    :precondition (and (not (empty-hand ?rob)) (in-hand ?obj ?rob) (grasped-with ?obj ?gid ?rob))
    :effect (and (empty-hand ?rob) (not (in-hand ?obj ?rob)) (not (holding-part ?rob))
                 (not (grasped-with ?obj ?gid ?rob)) (not (in-reach ?obj ?rob))))
)
