; A tower c on b on a, and d alone; turn it upside down with d at the bottom.
(define (problem towers-2)
  (:domain towers)
  (:objects a b c d - crate)
  (:init (on-floor a) (over b a) (over c b) (free-top c) (on-floor d) (free-top d))
  (:goal (and (over a b) (over b c) (over c d))))
