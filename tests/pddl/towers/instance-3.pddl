; Two towers of three; swap their middles.
(define (problem towers-3)
  (:domain towers)
  (:objects a b c d e f - crate)
  (:init (on-floor a) (over b a) (over c b) (free-top c)
         (on-floor d) (over e d) (over f e) (free-top f))
  (:goal (and (over e a) (over c e) (over b d) (over f b))))
