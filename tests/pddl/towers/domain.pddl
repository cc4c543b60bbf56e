; A crane builds towers of crates: it lifts a crate that nothing is on, lowers it to the
; floor or sets it on another crate, and can hold one crate at a time.
; Written for metaskill's tests.
(define (domain towers)
  (:requirements :strips :typing :negative-preconditions :equality)
  (:types crate)
  (:predicates
    (over ?x - crate ?y - crate)
    (on-floor ?x - crate)
    (free-top ?x - crate)
    (lifted ?x - crate)
    (crane-busy))
  (:action lift
    :parameters (?x - crate)
    :precondition (and (free-top ?x) (on-floor ?x) (not (crane-busy)))
    :effect (and (lifted ?x) (crane-busy) (not (on-floor ?x)) (not (free-top ?x))))
  (:action lower
    :parameters (?x - crate)
    :precondition (lifted ?x)
    :effect (and (on-floor ?x) (free-top ?x) (not (lifted ?x)) (not (crane-busy))))
  (:action stack
    :parameters (?x - crate ?y - crate)
    :precondition (and (lifted ?x) (free-top ?y) (not (= ?x ?y)))
    :effect (and (over ?x ?y) (free-top ?x) (not (free-top ?y)) (not (lifted ?x))
                 (not (crane-busy))))
  (:action unstack
    :parameters (?x - crate ?y - crate)
    :precondition (and (over ?x ?y) (free-top ?x) (not (crane-busy)))
    :effect (and (lifted ?x) (crane-busy) (free-top ?y) (not (over ?x ?y))
                 (not (free-top ?x)))))
