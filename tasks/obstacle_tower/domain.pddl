; Obstacle Tower (SLAP): put block T on the target pad, which a tower of obstacle blocks covers.
; The six operators of the SLAP reference (pybullet-blocks' Obstacle Tower planning model), verbatim:
; one object type for the table, the pad and the blocks, told apart by IsMovable / IsTarget.
; On(?a, ?b) means a rests on b; NothingOn(?o) that no block rests on o. The pad always rests on the
; table, so NothingOn(table) never holds.
(define (domain obstacle_tower)
  (:requirements :strips :typing)
  (:types robot obj)
  (:predicates
    (On ?a - obj ?b - obj)
    (NothingOn ?o - obj)
    (Holding ?r - robot ?o - obj)
    (NotHolding ?r - robot ?o - obj)
    (GripperEmpty ?r - robot)
    (IsMovable ?o - obj)
    (NotIsMovable ?o - obj)
    (IsTarget ?o - obj)
    (NotIsTarget ?o - obj))

  (:action Pick
    :parameters (?r - robot ?o - obj ?s - obj)
    :precondition (and (IsMovable ?o) (NotIsMovable ?s) (GripperEmpty ?r) (NothingOn ?o) (On ?o ?s)
                       (NotIsTarget ?s))
    :effect (and (Holding ?r ?o) (not (GripperEmpty ?r)) (not (On ?o ?s)) (not (NotHolding ?r ?o))))

  (:action PickFromTarget
    :parameters (?r - robot ?o - obj ?s - obj)
    :precondition (and (IsMovable ?o) (NotIsMovable ?s) (GripperEmpty ?r) (NothingOn ?o) (On ?o ?s)
                       (IsTarget ?s))
    :effect (and (Holding ?r ?o) (NothingOn ?s)
                 (not (GripperEmpty ?r)) (not (On ?o ?s)) (not (NotHolding ?r ?o))))

  (:action Place
    :parameters (?r - robot ?o - obj ?s - obj)
    :precondition (and (Holding ?r ?o) (NotIsMovable ?s) (NotIsTarget ?s))
    :effect (and (On ?o ?s) (GripperEmpty ?r) (NotHolding ?r ?o) (not (Holding ?r ?o))))

  (:action PlaceInTarget
    :parameters (?r - robot ?o - obj ?s - obj)
    :precondition (and (Holding ?r ?o) (NotIsMovable ?s) (NothingOn ?s) (IsTarget ?s))
    :effect (and (On ?o ?s) (GripperEmpty ?r) (NotHolding ?r ?o)
                 (not (Holding ?r ?o)) (not (NothingOn ?s))))

  (:action Unstack
    :parameters (?r - robot ?o - obj ?s - obj)
    :precondition (and (IsMovable ?o) (IsMovable ?s) (GripperEmpty ?r) (NothingOn ?o) (On ?o ?s)
                       (NotHolding ?r ?s))
    :effect (and (Holding ?r ?o) (NothingOn ?s)
                 (not (GripperEmpty ?r)) (not (On ?o ?s)) (not (NotHolding ?r ?o))))

  (:action Stack
    :parameters (?r - robot ?o - obj ?s - obj)
    :precondition (and (Holding ?r ?o) (NothingOn ?s) (IsMovable ?s) (NotHolding ?r ?s))
    :effect (and (On ?o ?s) (GripperEmpty ?r) (NotHolding ?r ?o)
                 (not (NothingOn ?s)) (not (Holding ?r ?o)))))
