; Two towns. North has a depot and an airfield; in south, port2 is both a depot and an
; airfield. A parcel at south's depot2 goes to north's depot1.
(define (problem courier-1)
  (:domain courier)
  (:objects
    depot1 depot2 - depot field1 - airfield
    port2 - depot port2 - airfield
    van1 van2 - van jet - plane
    box1 box2 - parcel)
  (:init
    (same-town depot1 field1) (same-town field1 depot1)
    (same-town depot2 port2) (same-town port2 depot2)
    (vehicle-at van1 depot1) (vehicle-at van2 port2) (vehicle-at jet field1)
    (parcel-at box1 depot2) (parcel-at box2 field1))
  (:goal (parcel-at box1 depot1)))
