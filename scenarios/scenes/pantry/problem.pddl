; container1 is closed by lid1; container2 stands open with its lid beside it.
(define (problem pantry-1)
  (:domain pantry)
  (:objects
    container1 container2 - container
    lid1 lid2 - lid
    cube1 cube2 duck - item)
  (:init
    (hand-empty)
    (closed container1)
    (covering lid1 container1)
    (lid-of lid1 container1)
    (lid-of lid2 container2)
    (on-shelf lid2)
    (on-shelf cube1)
    (on-shelf cube2)
    (on-shelf duck))
  (:goal (inside container1 cube1))
)
