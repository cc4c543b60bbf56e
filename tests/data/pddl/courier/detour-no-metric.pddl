; As courier-detour without a metric: the plan should be short, not cheap. The direct road from west to east is long; the way round through mid is cheaper but takes
; one more step. The object list ends with "- bike" and no names, which Fast Downward accepts.
(define (problem courier-detour-no-metric)
  (:domain courier)
  (:objects west mid east - site parcel1 - parcel van1 - van - bike)
  (:init (at van1 west) (at parcel1 west)
         (road west east) (road east west) (road west mid) (road mid west)
         (road mid east) (road east mid) (road east hub) (road hub east)
         (= (road-length west east) 10) (= (road-length east west) 10)
         (= (road-length west mid) 2) (= (road-length mid west) 2)
         (= (road-length mid east) 2) (= (road-length east mid) 2)
         (= (road-length east hub) 1) (= (road-length hub east) 1)
         (= (total-cost) 0))
  (:goal (at parcel1 east)))
