; Three halls; the bags change places around the ring.
(define (problem porter-2)
  (:domain porter)
  (:objects east west north left right bag1 bag2 bag3)
  (:init (hall east) (hall west) (hall north) (arm left) (arm right)
         (bag bag1) (bag bag2) (bag bag3)
         (porter-in north) (arm-empty left) (arm-empty right)
         (bag-in bag1 east) (bag-in bag2 west) (bag-in bag3 north))
  (:goal (and (bag-in bag1 west) (bag-in bag2 north) (bag-in bag3 east))))
