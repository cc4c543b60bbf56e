; A courier firm, written for the planner tests: vans drive between sites over roads whose
; lengths the problem gives, bikes ride lanes for free, parcels travel inside vehicles, and a
; parcel can be sealed only at the hub (a constant) once its gate has been opened by an
; action without parameters. `at` takes either a vehicle or a parcel. (Fast Downward accepts
; `either` in predicate declarations but not in action parameters; our own reader takes both.)
(define (domain courier)
  (:requirements :strips :typing :equality :negative-preconditions :action-costs)
  (:types van bike - vehicle
          vehicle parcel - movable
          site)
  (:constants hub - site)
  (:predicates
    (at ?m - (either vehicle parcel) ?s - site)
    (in ?p - parcel ?v - vehicle)
    (road ?a ?b - site)
    (lane ?a ?b - site)
    (gate-open)
    (sealed ?p - parcel))
  (:functions
    (total-cost) - number
    (road-length ?a ?b - site) - number)
  (:action open-gate
    :parameters ()
    :precondition (not (gate-open))
    :effect (and (gate-open) (increase (total-cost) 1)))
  (:action drive
    :parameters (?v - van ?from ?to - site)
    :precondition (and (at ?v ?from) (road ?from ?to) (not (= ?from ?to)))
    :effect (and (not (at ?v ?from)) (at ?v ?to)
                 (increase (total-cost) (road-length ?from ?to))))
  (:action ride
    :parameters (?b - bike ?from ?to - site)
    :precondition (and (at ?b ?from) (lane ?from ?to))
    :effect (and (not (at ?b ?from)) (at ?b ?to)))
  (:action load
    :parameters (?p - parcel ?v - vehicle ?s - site)
    :precondition (and (at ?p ?s) (at ?v ?s) (not (sealed ?p)))
    :effect (and (not (at ?p ?s)) (in ?p ?v) (increase (total-cost) 1)))
  (:action unload
    :parameters (?p - parcel ?v - vehicle ?s - site)
    :precondition (and (in ?p ?v) (at ?v ?s))
    :effect (and (not (in ?p ?v)) (at ?p ?s) (increase (total-cost) 1)))
  (:action seal
    :parameters (?p - parcel)
    :precondition (and (at ?p hub) (gate-open))
    :effect (and (sealed ?p) (increase (total-cost) 2))))
