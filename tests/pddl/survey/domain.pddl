; Probes survey a terrain: they travel along paths between sites, dig a soil sample into their
; bin where there is soil, and report what they dug from a site in sight of the hub.
; Written for metaskill's tests.
(define (domain survey)
  (:requirements :strips :typing)
  (:types site probe bin)
  (:constants hub - site)
  (:predicates
    (probe-at ?p - probe ?s - site)
    (path ?from - site ?to - site)
    (in-sight ?s - site ?t - site)
    (has-soil ?s - site)
    (bin-of ?b - bin ?p - probe)
    (bin-empty ?b - bin)
    (bin-full ?b - bin)
    (sample-of ?p - probe ?s - site)
    (reported ?s - site))
  (:action travel
    :parameters (?p - probe ?from - site ?to - site)
    :precondition (and (probe-at ?p ?from) (path ?from ?to))
    :effect (and (probe-at ?p ?to) (not (probe-at ?p ?from))))
  (:action dig
    :parameters (?p - probe ?b - bin ?s - site)
    :precondition (and (probe-at ?p ?s) (has-soil ?s) (bin-of ?b ?p) (bin-empty ?b))
    :effect (and (bin-full ?b) (not (bin-empty ?b)) (sample-of ?p ?s) (not (has-soil ?s))))
  (:action empty-bin
    :parameters (?p - probe ?b - bin)
    :precondition (and (bin-of ?b ?p) (bin-full ?b))
    :effect (and (bin-empty ?b) (not (bin-full ?b))))
  (:action report
    :parameters (?p - probe ?s - site ?from - site)
    :precondition (and (probe-at ?p ?from) (in-sight ?from hub) (sample-of ?p ?s))
    :effect (reported ?s)))
