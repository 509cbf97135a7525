; Cleanup Table (SLAP): put every toy and the wiper from the table into the bin.
; The four operators of the SLAP reference (pybullet-blocks' Cleanup Table planning model: ReachObjaverse,
; GraspObjaverse, LiftObjaverse, Drop). One object type for the table, the bin, the toys and the wiper,
; told apart by IsMovable. ReadyPick(?r, ?o): the open hand hovers just above o's grasp point while o is
; on the table; HandReadyPick(?r): the hand is near no object; AboveEverything(?o): o's lowest point is
; 10 cm above the table top. Drop works onto either fixed surface (table or bin), as in the reference.
(define (domain cleanup_table)
  (:requirements :strips :typing)
  (:types robot obj)
  (:predicates
    (On ?a - obj ?b - obj)
    (ReadyPick ?r - robot ?o - obj)
    (NotReadyPick ?r - robot ?o - obj)
    (HandReadyPick ?r - robot)
    (Holding ?r - robot ?o - obj)
    (NotHolding ?r - robot ?o - obj)
    (GripperEmpty ?r - robot)
    (AboveEverything ?o - obj)
    (NotAboveEverything ?o - obj)
    (IsMovable ?o - obj)
    (NotIsMovable ?o - obj))

  (:action Reach
    :parameters (?r - robot ?o - obj)
    :precondition (and (IsMovable ?o) (GripperEmpty ?r) (NotReadyPick ?r ?o) (HandReadyPick ?r))
    :effect (and (ReadyPick ?r ?o) (not (NotReadyPick ?r ?o)) (not (HandReadyPick ?r))))

  (:action Grasp
    :parameters (?r - robot ?o - obj ?s - obj)
    :precondition (and (IsMovable ?o) (NotIsMovable ?s) (GripperEmpty ?r) (On ?o ?s) (NotHolding ?r ?o)
                       (ReadyPick ?r ?o))
    :effect (and (Holding ?r ?o) (NotReadyPick ?r ?o)
                 (not (NotHolding ?r ?o)) (not (GripperEmpty ?r)) (not (ReadyPick ?r ?o)) (not (On ?o ?s))))

  (:action Lift
    :parameters (?r - robot ?o - obj)
    :precondition (and (IsMovable ?o) (Holding ?r ?o) (NotAboveEverything ?o))
    :effect (and (AboveEverything ?o) (not (NotAboveEverything ?o))))

  (:action Drop
    :parameters (?r - robot ?o - obj ?s - obj)
    :precondition (and (AboveEverything ?o) (Holding ?r ?o) (NotIsMovable ?s))
    :effect (and (NotAboveEverything ?o) (On ?o ?s) (GripperEmpty ?r) (NotHolding ?r ?o) (HandReadyPick ?r)
                 (not (AboveEverything ?o)) (not (Holding ?r ?o)))))
