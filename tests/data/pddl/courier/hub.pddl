; A parcel to seal at the hub (a domain constant): the gate must be opened first, by an
; action with an empty parameter list. Bikes ride lanes for free and may carry the parcel.
(define (problem courier-hub)
  (:domain courier)
  (:objects west east - site parcel1 - parcel van1 - van bike1 - bike)
  (:init (at van1 west) (at parcel1 west) (at bike1 west)
         (road west east) (road east hub) (road hub west)
         (lane west east) (lane east hub)
         (= (road-length west east) 3) (= (road-length east hub) 3)
         (= (road-length hub west) 3))
  (:goal (and (sealed parcel1) (at bike1 hub)))
  (:metric minimize (total-cost)))
