; Ground truth of the pantry scene: what really happens when the robot acts.
(define (domain pantry)
  (:requirements :strips :typing :negative-preconditions)
  (:types
    container lid item - thing)
  (:predicates
    (hand-empty)
    (holding ?x - thing)
    (on-shelf ?x - thing)
    (closed ?c - container)
    (lid-of ?l - lid ?c - container)
    (covering ?l - lid ?c - container)
    (inside ?c - container ?i - item))
  (:action grasp
    :parameters (?obj - thing)
    :precondition (and (hand-empty) (on-shelf ?obj))
    :effect (and (holding ?obj) (not (hand-empty)) (not (on-shelf ?obj))))
  (:action open-lid
    :parameters (?l - lid ?c - container)
    :precondition (and (hand-empty) (covering ?l ?c))
    :effect (and (holding ?l) (not (hand-empty)) (not (covering ?l ?c)) (not (closed ?c))))
  (:action place
    :parameters (?obj - thing)
    :precondition (holding ?obj)
    :effect (and (on-shelf ?obj) (hand-empty) (not (holding ?obj))))
  (:action put-in
    :parameters (?i - item ?c - container)
    :precondition (and (holding ?i) (not (closed ?c)))
    :effect (and (inside ?c ?i) (hand-empty) (not (holding ?i))))
  (:action close-lid
    :parameters (?l - lid ?c - container)
    :precondition (and (holding ?l) (lid-of ?l ?c) (not (closed ?c)))
    :effect (and (covering ?l ?c) (closed ?c) (hand-empty) (not (holding ?l))))
)
