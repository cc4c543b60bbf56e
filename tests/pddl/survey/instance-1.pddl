; One probe; soil at s2; the hub is in sight from s1 only.
(define (problem survey-1)
  (:domain survey)
  (:objects s0 s1 s2 s3 - site probe1 - probe bin1 - bin)
  (:init
    (probe-at probe1 s0)
    (path s0 s1) (path s1 s0) (path s1 s2) (path s2 s1) (path s0 s3) (path s3 s0)
    (in-sight s1 hub) (in-sight hub s1)
    (has-soil s2)
    (bin-of bin1 probe1) (bin-empty bin1))
  (:goal (reported s2)))
