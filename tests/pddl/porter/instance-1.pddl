; Two halls, three bags in the first; all go to the second.
(define (problem porter-1)
  (:domain porter)
  (:objects east west left right bag1 bag2 bag3)
  (:init (hall east) (hall west) (arm left) (arm right)
         (bag bag1) (bag bag2) (bag bag3)
         (porter-in east) (arm-empty left) (arm-empty right)
         (bag-in bag1 east) (bag-in bag2 east) (bag-in bag3 east))
  (:goal (and (bag-in bag1 west) (bag-in bag2 west) (bag-in bag3 west))))
