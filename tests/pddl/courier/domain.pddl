; Couriers move parcels: vans drive between places of one town, planes fly between
; airfields, and either takes parcels aboard and sets them down where it is.
; Written for metaskill's tests.
(define (domain courier)
  (:requirements :strips :typing)
  (:types
    place vehicle parcel - object
    depot airfield - place
    van plane - vehicle)
  (:predicates
    (vehicle-at ?v - vehicle ?p - place)
    (parcel-at ?c - parcel ?p - place)
    (aboard ?c - parcel ?v - vehicle)
    (same-town ?a - place ?b - place))
  (:action load
    :parameters (?c - parcel ?v - vehicle ?p - place)
    :precondition (and (parcel-at ?c ?p) (vehicle-at ?v ?p))
    :effect (and (aboard ?c ?v) (not (parcel-at ?c ?p))))
  (:action unload
    :parameters (?c - parcel ?v - vehicle ?p - place)
    :precondition (and (aboard ?c ?v) (vehicle-at ?v ?p))
    :effect (and (parcel-at ?c ?p) (not (aboard ?c ?v))))
  (:action drive
    :parameters (?v - van ?from - place ?to - place)
    :precondition (and (vehicle-at ?v ?from) (same-town ?from ?to))
    :effect (and (vehicle-at ?v ?to) (not (vehicle-at ?v ?from))))
  (:action fly
    :parameters (?v - plane ?from - airfield ?to - airfield)
    :precondition (vehicle-at ?v ?from)
    :effect (and (vehicle-at ?v ?to) (not (vehicle-at ?v ?from)))))
