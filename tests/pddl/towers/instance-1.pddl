; Four crates on the floor; build d on c on b on a.
(define (problem towers-1)
  (:domain towers)
  (:objects a b c d - crate)
  (:init (on-floor a) (on-floor b) (on-floor c) (on-floor d)
         (free-top a) (free-top b) (free-top c) (free-top d))
  (:goal (and (over d c) (over c b) (over b a))))
