; Untyped, with a constant: power flows from the mains (a constant the problem never lists)
; along wires to lamps; a wire never connects a point to itself.
(define (domain lamps)
  (:requirements :strips :equality :negative-preconditions)
  (:constants mains)
  (:predicates (wired ?a ?b) (powered ?x) (switched-on))
  (:action switch-on
    :parameters ()
    :precondition (not (switched-on))
    :effect (and (switched-on) (powered mains)))
  (:action feed
    :parameters (?from ?to)
    :precondition (and (powered ?from) (wired ?from ?to) (not (= ?from ?to)))
    :effect (powered ?to)))
