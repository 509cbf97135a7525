; Cluttered Drawer (SLAP): take the target block out of a drawer in which four blockers surround it tightly,
; and put it on the table. The ten operators of the SLAP reference (OPERATORS_DRAWER), with its
; deliberate asymmetry: GraspNonTarget keeps the Blocking atoms of the lifted blocker; only placing it
; elsewhere in the drawer (Place<Side>Object) clears that side of the target.
; One object type for the table, the drawer and the blocks, told apart by IsTable / IsDrawer / IsMovable.
(define (domain cluttered_drawer)
  (:requirements :strips :typing)
  (:types robot obj)
  (:predicates
    (On ?o - obj ?s - obj)
    (ReadyPick ?r - robot ?o - obj)
    (NotReadyPick ?r - robot ?o - obj)
    (HandReadyPick ?r - robot)
    (Holding ?r - robot ?o - obj)
    (NotHolding ?r - robot ?o - obj)
    (GripperEmpty ?r - robot)
    (IsTargetObject ?o - obj)
    (NotIsTargetObject ?o - obj)
    (BlockingLeft ?b - obj ?t - obj)
    (BlockingRight ?b - obj ?t - obj)
    (BlockingFront ?b - obj ?t - obj)
    (BlockingBack ?b - obj ?t - obj)
    (LeftClear ?t - obj)
    (RightClear ?t - obj)
    (FrontClear ?t - obj)
    (BackClear ?t - obj)
    (IsMovable ?o - obj)
    (NotIsMovable ?o - obj)
    (IsTable ?s - obj)
    (IsDrawer ?s - obj))

  (:action Reach
    :parameters (?r - robot ?o - obj)
    :precondition (and (IsMovable ?o) (GripperEmpty ?r) (NotReadyPick ?r ?o) (HandReadyPick ?r))
    :effect (and (ReadyPick ?r ?o) (not (NotReadyPick ?r ?o)) (not (HandReadyPick ?r))))

  (:action GraspLeftRight
    :parameters (?r - robot ?o - obj ?blo - obj ?blo2 - obj ?s - obj)
    :precondition (and (IsTargetObject ?o) (IsMovable ?o) (NotIsMovable ?s) (GripperEmpty ?r) (On ?o ?s)
                       (IsDrawer ?s) (NotHolding ?r ?o) (ReadyPick ?r ?o) (LeftClear ?o) (RightClear ?o)
                       (BlockingBack ?blo ?o) (BlockingFront ?blo2 ?o))
    :effect (and (Holding ?r ?o) (NotReadyPick ?r ?o) (FrontClear ?o) (BackClear ?o)
                 (not (NotHolding ?r ?o)) (not (GripperEmpty ?r)) (not (ReadyPick ?r ?o)) (not (On ?o ?s))
                 (not (BlockingBack ?blo ?o)) (not (BlockingFront ?blo2 ?o))))

  (:action GraspFrontBack
    :parameters (?r - robot ?o - obj ?blo - obj ?blo2 - obj ?s - obj)
    :precondition (and (IsTargetObject ?o) (IsMovable ?o) (NotIsMovable ?s) (GripperEmpty ?r) (On ?o ?s)
                       (IsDrawer ?s) (NotHolding ?r ?o) (ReadyPick ?r ?o) (FrontClear ?o) (BackClear ?o)
                       (BlockingLeft ?blo ?o) (BlockingRight ?blo2 ?o))
    :effect (and (Holding ?r ?o) (NotReadyPick ?r ?o) (LeftClear ?o) (RightClear ?o)
                 (not (NotHolding ?r ?o)) (not (GripperEmpty ?r)) (not (ReadyPick ?r ?o)) (not (On ?o ?s))
                 (not (BlockingLeft ?blo ?o)) (not (BlockingRight ?blo2 ?o))))

  (:action GraspFullClear
    :parameters (?r - robot ?o - obj ?s - obj)
    :precondition (and (IsTargetObject ?o) (IsMovable ?o) (NotIsMovable ?s) (GripperEmpty ?r) (On ?o ?s)
                       (IsDrawer ?s) (NotHolding ?r ?o) (ReadyPick ?r ?o) (LeftClear ?o) (RightClear ?o)
                       (FrontClear ?o) (BackClear ?o))
    :effect (and (Holding ?r ?o) (NotReadyPick ?r ?o)
                 (not (NotHolding ?r ?o)) (not (GripperEmpty ?r)) (not (ReadyPick ?r ?o)) (not (On ?o ?s))))

  (:action GraspNonTarget
    :parameters (?r - robot ?o - obj ?s - obj)
    :precondition (and (IsMovable ?o) (NotIsTargetObject ?o) (GripperEmpty ?r) (On ?o ?s) (IsDrawer ?s)
                       (NotHolding ?r ?o) (ReadyPick ?r ?o))
    :effect (and (Holding ?r ?o) (NotReadyPick ?r ?o)
                 (not (NotHolding ?r ?o)) (not (GripperEmpty ?r)) (not (ReadyPick ?r ?o)) (not (On ?o ?s))))

  (:action PlaceTarget
    :parameters (?r - robot ?o - obj ?s - obj)
    :precondition (and (Holding ?r ?o) (NotIsMovable ?s) (IsTargetObject ?o) (IsTable ?s))
    :effect (and (On ?o ?s) (GripperEmpty ?r) (NotHolding ?r ?o) (HandReadyPick ?r) (not (Holding ?r ?o))))

  (:action PlaceFrontObject
    :parameters (?r - robot ?o - obj ?t - obj ?s - obj)
    :precondition (and (IsTargetObject ?t) (Holding ?r ?o) (NotIsTargetObject ?o) (IsDrawer ?s)
                       (BlockingFront ?o ?t))
    :effect (and (On ?o ?s) (GripperEmpty ?r) (NotHolding ?r ?o) (FrontClear ?t) (HandReadyPick ?r)
                 (not (Holding ?r ?o)) (not (BlockingFront ?o ?t))))

  (:action PlaceBackObject
    :parameters (?r - robot ?o - obj ?t - obj ?s - obj)
    :precondition (and (IsTargetObject ?t) (Holding ?r ?o) (NotIsTargetObject ?o) (IsDrawer ?s)
                       (BlockingBack ?o ?t))
    :effect (and (On ?o ?s) (GripperEmpty ?r) (NotHolding ?r ?o) (BackClear ?t) (HandReadyPick ?r)
                 (not (Holding ?r ?o)) (not (BlockingBack ?o ?t))))

  (:action PlaceLeftObject
    :parameters (?r - robot ?o - obj ?t - obj ?s - obj)
    :precondition (and (IsTargetObject ?t) (Holding ?r ?o) (NotIsTargetObject ?o) (IsDrawer ?s)
                       (BlockingLeft ?o ?t))
    :effect (and (On ?o ?s) (GripperEmpty ?r) (NotHolding ?r ?o) (LeftClear ?t) (HandReadyPick ?r)
                 (not (Holding ?r ?o)) (not (BlockingLeft ?o ?t))))

  (:action PlaceRightObject
    :parameters (?r - robot ?o - obj ?t - obj ?s - obj)
    :precondition (and (IsTargetObject ?t) (Holding ?r ?o) (NotIsTargetObject ?o) (IsDrawer ?s)
                       (BlockingRight ?o ?t))
    :effect (and (On ?o ?s) (GripperEmpty ?r) (NotHolding ?r ?o) (RightClear ?t) (HandReadyPick ?r)
                 (not (Holding ?r ?o)) (not (BlockingRight ?o ?t)))))
