; Obstacle 2D: put the target block on the target region, which obstacle blocks overlap.
; The four operators of the SLAP paper (Pick, Place, PickFromTarget, PlaceInTarget), plus
; PickFromSharedTarget for tasks where two obstacles overlap the region at once: Clear(?s) must only be
; added when the last overlapping block leaves, so OnlyOverlap / SharedOverlap track whether a block is
; the sole one overlapping the region.
(define (domain obstacle2d)
  (:requirements :strips :typing)
  (:types robot block surface)
  (:predicates
    (On ?b - block ?s - surface)
    (Overlap ?b - block ?s - surface)
    (OnlyOverlap ?b - block ?s - surface)
    (SharedOverlap ?b - block ?s - surface)
    (Holding ?r - robot ?b - block)
    (GripperEmpty ?r - robot)
    (Clear ?s - surface)
    (IsTarget ?s - surface)
    (NotIsTarget ?s - surface))

  (:action Pick
    :parameters (?r - robot ?b - block ?s - surface)
    :precondition (and (GripperEmpty ?r) (On ?b ?s) (NotIsTarget ?s))
    :effect (and (Holding ?r ?b) (not (GripperEmpty ?r)) (not (On ?b ?s))))

  (:action PickFromTarget
    :parameters (?r - robot ?b - block ?s - surface)
    :precondition (and (GripperEmpty ?r) (OnlyOverlap ?b ?s) (IsTarget ?s))
    :effect (and (Holding ?r ?b) (Clear ?s)
                 (not (GripperEmpty ?r)) (not (Overlap ?b ?s)) (not (OnlyOverlap ?b ?s)) (not (On ?b ?s))))

  (:action PickFromSharedTarget
    :parameters (?r - robot ?b - block ?other - block ?s - surface)
    :precondition (and (GripperEmpty ?r) (SharedOverlap ?b ?s) (SharedOverlap ?other ?s) (IsTarget ?s))
    :effect (and (Holding ?r ?b) (OnlyOverlap ?other ?s)
                 (not (GripperEmpty ?r)) (not (Overlap ?b ?s)) (not (SharedOverlap ?b ?s))
                 (not (SharedOverlap ?other ?s)) (not (On ?b ?s))))

  (:action Place
    :parameters (?r - robot ?b - block ?s - surface)
    :precondition (and (Holding ?r ?b) (Clear ?s) (NotIsTarget ?s))
    :effect (and (On ?b ?s) (GripperEmpty ?r) (not (Holding ?r ?b))))

  (:action PlaceInTarget
    :parameters (?r - robot ?b - block ?s - surface)
    :precondition (and (Holding ?r ?b) (Clear ?s) (IsTarget ?s))
    :effect (and (On ?b ?s) (Overlap ?b ?s) (OnlyOverlap ?b ?s) (GripperEmpty ?r)
                 (not (Holding ?r ?b)) (not (Clear ?s)))))
