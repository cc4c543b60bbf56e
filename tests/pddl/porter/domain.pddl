; A porter with two arms carries bags between halls. Untyped: what a thing is, is said by a
; unary predicate. Written for metaskill's tests.
(define (domain porter)
  (:requirements :strips)
  (:predicates
    (hall ?h) (bag ?b) (arm ?a)
    (porter-in ?h) (bag-in ?b ?h) (arm-empty ?a) (carrying ?a ?b))
  (:action walk
    :parameters (?from ?to)
    :precondition (and (hall ?from) (hall ?to) (porter-in ?from))
    :effect (and (porter-in ?to) (not (porter-in ?from))))
  (:action take
    :parameters (?b ?h ?a)
    :precondition (and (bag ?b) (hall ?h) (arm ?a) (bag-in ?b ?h) (porter-in ?h) (arm-empty ?a))
    :effect (and (carrying ?a ?b) (not (bag-in ?b ?h)) (not (arm-empty ?a))))
  (:action put
    :parameters (?b ?h ?a)
    :precondition (and (bag ?b) (hall ?h) (arm ?a) (carrying ?a ?b) (porter-in ?h))
    :effect (and (bag-in ?b ?h) (arm-empty ?a) (not (carrying ?a ?b)))))
