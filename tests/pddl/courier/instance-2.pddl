; The same towns; both parcels change towns.
(define (problem courier-2)
  (:domain courier)
  (:objects
    depot1 depot2 - depot field1 - airfield
    port2 - depot port2 - airfield
    van1 van2 - van jet - plane
    box1 box2 - parcel)
  (:init
    (same-town depot1 field1) (same-town field1 depot1)
    (same-town depot2 port2) (same-town port2 depot2)
    (vehicle-at van1 depot1) (vehicle-at van2 depot2) (vehicle-at jet port2)
    (parcel-at box1 depot2) (parcel-at box2 depot1))
  (:goal (and (parcel-at box1 depot1) (parcel-at box2 depot2))))
