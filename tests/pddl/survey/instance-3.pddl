; One probe with a full bin, far from the soil at s4; the hub is in sight from s2.
(define (problem survey-3)
  (:domain survey)
  (:objects s0 s1 s2 s3 s4 - site probe1 - probe bin1 - bin)
  (:init
    (probe-at probe1 s0)
    (path s0 s1) (path s1 s0) (path s1 s2) (path s2 s1) (path s2 s3) (path s3 s2)
    (path s3 s4) (path s4 s3)
    (in-sight s2 hub)
    (has-soil s4) (has-soil s1)
    (bin-of bin1 probe1) (bin-full bin1))
  (:goal (reported s4)))
