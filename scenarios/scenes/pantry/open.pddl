; Both containers stand open, their lids on the shelf; a can instead of the duck.
(define (problem pantry-open)
  (:domain pantry)
  (:objects
    container1 container2 - container
    lid1 lid2 - lid
    cube1 cube2 can - item)
  (:init
    (hand-empty)
    (lid-of lid1 container1)
    (lid-of lid2 container2)
    (on-shelf lid1)
    (on-shelf lid2)
    (on-shelf cube1)
    (on-shelf cube2)
    (on-shelf can))
  (:goal (inside container2 can))
)
