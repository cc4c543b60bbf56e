; Two probes; soil at s1 and s3; the hub is in sight from s2 and from the hub itself.
(define (problem survey-2)
  (:domain survey)
  (:objects s0 s1 s2 s3 - site probe1 probe2 - probe bin1 bin2 - bin)
  (:init
    (probe-at probe1 s0) (probe-at probe2 hub)
    (path s0 s1) (path s1 s0) (path s1 s2) (path s2 s1) (path s2 s3) (path s3 s2)
    (path hub s3) (path s3 hub)
    (in-sight s2 hub) (in-sight hub hub)
    (has-soil s1) (has-soil s3)
    (bin-of bin1 probe1) (bin-empty bin1) (bin-of bin2 probe2) (bin-empty bin2))
  (:goal (and (reported s1) (reported s3))))
