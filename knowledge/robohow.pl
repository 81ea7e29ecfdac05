/*  robohow rules: feasibility, action sequences and task specs over the ontology's triples.

    The facts are the knowledge base's inferred graph (ontology/kb.py: the asserted Turtle
    files plus what HermiT derived), loaded with semweb.  The rules are a small surface in
    the KnowRob / SRDL style:

      has_capability(R, C)      the platform has the capability (asserted or inferred)
      requires(X, C)            X (an action, behaviour, spec, capability, ...) needs C
      uses(X, Y)                X uses Y (action -> template -> constraint -> behaviour ...)

    feasible/4 asks, for every primitive action of a task, which capabilities the robot
    lacks, which feature roles the object does not provide and whether the object's joint
    moves as far as the task drives it, and explains each as a chain down to the missing
    component, behaviour, expression family, feature or joint limit:

      roll (dough on pr2): constraint press_down -> behaviour physical_interaction
          -> needs PhysicalInteractionControl -> needs ForceSensingAtTool
          -> pr2 has no ToolWrenchSensor

    spec_json/3 binds the task's constraint templates to the object's features and writes
    the task-language program (controller/language.py) as JSON, by the binding rules of
    ontology/VOCABULARY.md ("From a template to a program").

    Every public predicate that answers Python (knowledge/reasoner.py) writes JSON to a
    string, so that pyswip only ever passes atoms in and one string out.
*/
:- module(robohow,
          [ load_kb/1,                 % +File (N-Triples or Turtle)
            robot/1, object/1, task/1,  % ?Name
            has_capability/2,          % ?RobotIRI, ?CapabilityIRI
            primitive_action/3,        % +ActivityIRI, -Name, -ActionIRI (in order)
            action_verdict/5,          % +Task, +Object, +Robot, -Name, -Missing
            feasible/4,                % +Task, +Object, +Robot, -Verdict
            feasibility_json/4,        % +Task, +Object, +Robot, -JSONString
            feasibility_json/5,        % +Task, +Object, +Robot, +Options, -JSONString
            matrix_json/3,             % +Task, +Object, -JSONString (every robot)
            matrix_json/4,             % +Task, +Object, +Options, -JSONString
            actions_json/3,            % +Task, +Object, -JSONString
            actions_json/4,            % +Task, +Object, +Options, -JSONString
            spec_json/3,               % +Task, +Object, -JSONString
            spec_json/4,               % +Task, +Object, +Action ('' for all), -JSONString
            spec_json/5,               % +Task, +Object, +Action, +Options, -JSONString
                                       % Options: [placement(far), part(Name)] (any of them)
            platform_spec_json/2,      % +Robot, -JSONString
            program_feasibility_json/3 % +Robot, +LanguageNames, -JSONString
          ]).
:- use_module(library(semweb/rdf11)).
:- use_module(library(semweb/turtle)).        % before rdf_load/2 of a .ttl file
:- use_module(library(semweb/rdf_ntriples)).  % the reasoner cache is N-Triples
:- use_module(library(http/json)).
:- use_module(library(apply)).
:- use_module(library(lists)).
:- use_module(library(ordsets)).
:- use_module(library(pairs)).

:- rdf_register_prefix(rh, 'https://robohow.invalid/ontology#').
:- rdf_meta triple(r, r, r), feature_playing(?, r, ?), kind_class(?, r), kind_of(r, ?), lit(r, r, -), comment_of(r, -).

%   resource-to-resource triples straight from rdf_db (rdf11's rdf/3 converts every object
%   for literals, which these lookups never need; it was half of a query's time)
triple(S, P, O) :- rdf_db:rdf(S, P, O).

%!  load_kb(+File) is det.
%   Replace the triple store's contents by File (format from the extension).
load_kb(File) :-
    abolish_all_tables,
    rdf_reset_db,
    (   file_name_extension(_, nt, File)
    ->  rdf_load(File, [format(ntriples), silent(true)])
    ;   rdf_load(File, [format(turtle), silent(true)])
    ).

% ------------------------------------------------------------------------------------------
% names: the KB's individuals are rh:<name>; the command line uses <name>
% ------------------------------------------------------------------------------------------
iri(Name, IRI) :- rdf_global_id(rh:Name, IRI).

name_of(IRI, Name) :-
    (   rdf_global_id(rh:Local, IRI) -> Name = Local ; Name = IRI ).

kind_class(robot,  rh:'Platform').
kind_class(object, rh:'Object').
kind_class(task,   rh:'Task').

named(Kind, Name) :-
    kind_class(Kind, Class),
    triple(I, rdf:type, Class),
    rdf_is_iri(I),
    name_of(I, Name).

robot(Name)  :- named(robot, Name).
object(Name) :- named(object, Name).
task(Name)   :- named(task, Name).

program_name(X, Name) :-
    (   rdf(X, rh:programName, S^^_) -> atom_string(Name, S) ; name_of(X, Name) ).

% ------------------------------------------------------------------------------------------
% capabilities and requirements (the SRDL-like core)
% ------------------------------------------------------------------------------------------
has_capability(R, C) :- triple(R, rh:hasCapability, C).
requires(X, C)       :- triple(X, rh:requiresCapability, C).
uses(X, Y)           :- triple(X, rh:uses, Y).
capability(C)        :- triple(C, rdf:type, rh:'Capability').

%   What follows from the knowledge base alone (not from a query) is tabled: computed once
%   per loaded knowledge base (load_kb/1 abolishes the tables), shared by every query.
:- table direct_requirement/2, need/3, lacking/3, role_path/3.

%!  direct_requirement(+X, -C) is nondet.
%   X needs C itself: not only through something X uses, nor through another of X's
%   requirements (requiresCapability is transitive and inferred along rh:uses, so the
%   graph holds every indirect need too; this is its transitive reduction).
direct_requirement(X, C) :-
    requires(X, C), C \== X,
    \+ ( uses(X, U), requires(U, C) ),
    \+ ( requires(X, M), M \== C, M \== X, requires(M, C) ).

%!  need(+X, +C, -Path) is nondet.
%   Path is a chain of used things from X to one that directly requires C.  The
%   requirements are inferred along rh:uses, so only things that require C are entered.
need(X, C, [X]) :- direct_requirement(X, C).
need(X, C, [X|Path]) :- uses(X, Y), requires(Y, C), need(Y, C, Path).

%!  lacking(+Robot, +Cap, -Why) is nondet.
%   Robot does not have Cap, for the reason Why: a list of steps ending in what is missing.
%   One solution per independent reason (each missing prerequisite or component); an
%   either-or capability gives one reason, none_of(Branches), with the reasons of each
%   alternative (Branches = [Alternative-Whys, ...]).
lacking(R, C, Why) :-
    \+ has_capability(R, C),
    findall(A, triple(C, rh:alternativeCapability, A), Alts),
    (   Alts \== []
    ->  findall(A-Whys, ( member(A, Alts), findall(W, lacking(R, A, W), Whys) ), Branches),
        Why = [none_of(Branches)]
    ;   findall(W, lacking_reason(R, C, W), Ws),
        (   Ws == [] -> Why = [not_derived(R, C)] ; member(Why, Ws) )
    ).

lacking_reason(R, C, [needs(P)|Sub]) :-
    direct_requirement(C, P), capability(P), lacking(R, P, Sub).
lacking_reason(R, C, [no_component(R, K)]) :-
    triple(C, rh:providedByComponent, K),
    \+ ( triple(R, rh:hasComponent, X), triple(X, rdf:type, K) ).
lacking_reason(R, C, [framework_lacks(F, B)]) :-
    triple(C, rh:forBehaviour, B),
    triple(R, rh:controlFramework, F),
    \+ triple(F, rh:implementsBehaviour, B).
lacking_reason(R, C, [framework_lacks(F, C)]) :-
    triple(C, rdf:type, rh:'ExpressionCapability'),
    triple(R, rh:controlFramework, F),
    \+ triple(F, rh:providesCapability, C).
lacking_reason(R, C, [no_control_framework(R)]) :-
    ( triple(C, rh:forBehaviour, _) ; triple(C, rdf:type, rh:'ExpressionCapability') ),
    \+ triple(R, rh:controlFramework, _).

% ------------------------------------------------------------------------------------------
% actions and feature roles
% ------------------------------------------------------------------------------------------
ordered_action(Activity, A) :-
    findall(I-A0, ( triple(Activity, rh:hasAction, A0), rdf(A0, rh:actionIndex, I^^_) ), Pairs),
    keysort(Pairs, Sorted),
    member(_-A, Sorted).

%!  primitive_action(+Activity, -Name, -Action) is nondet.
%   The activity's primitive actions in order; a composite action contributes the actions
%   of the activity it performs, named <composite>_<action>.
primitive_action(Activity, Name, Action) :-
    primitive_actions(Activity, Actions),
    member(Name-Action, Actions).

%   the list, once per knowledge base (a table keeps answers, but not their order)
:- table primitive_actions/2.
primitive_actions(for(Activity, R), Actions) :- !, robot_actions(Activity, R, Actions).
primitive_actions(Activity, Actions) :- robot_actions(Activity, none, Actions).

%   the actions for robot R (none: no robot, no variants)
robot_actions(placed(T, P), R, Actions) :- !,
    (   triple(P, rh:precededBy, Pre0) -> realised(Pre0, R, Pre), robot_actions(Pre, R, First) ; First = [] ),
    robot_actions(T, R, Main),
    append(First, Main, Actions).
robot_actions(Activity, R, Actions) :-
    findall(Name-Action, primitive_action_(Activity, R, Name, Action), Actions).

%!  realised(+X, +Robot, -V) is det.
%   What the robot does for the action or activity X: its variant for a capability the
%   robot has (rh:hasVariant V, V rh:forCapability C: a legged platform walks where a
%   wheeled one drives), else X itself.  With no robot (none), X.
realised(X, R, V) :-
    R \== none,
    triple(X, rh:hasVariant, V), triple(V, rh:forCapability, C), has_capability(R, C), !.
realised(X, _, X).

%!  activity_task(+Activity, -Task) is det.
%   The rules see a task under a placement as placed(Task, Placement): when the scene puts
%   the object out of the robot's reach (rh:far), the placement's activity comes first (its
%   rh:precededBy: go to the object).  Everything but the actions is the task's own.
activity_task(for(A, _), T) :- !, activity_task(A, T).
activity_task(placed(T, _), T) :- !.
activity_task(T, T).

%   the task's own activity (without what the placement put first), for the same robot
own_activity(for(A, R), for(T, R)) :- !, activity_task(A, T).
own_activity(A, T) :- activity_task(A, T).

%!  activity(+TaskIRI, +PlacementName, -Activity) is det.
activity(T, '', T) :- !.
activity(T, near, T) :- !.
activity(T, PN, placed(T, P)) :- iri(PN, P).

primitive_action_(Activity, R, Name, Action) :-
    ordered_action(Activity, A00),
    realised(A00, R, A0),
    program_name(A0, N0),
    (   triple(A0, rh:performs, Sub0)
    ->  realised(Sub0, R, Sub),
        primitive_action_(Sub, R, N1, Action),
        atomic_list_concat([N0, '_', N1], Name)
    ;   Action = A0, Name = N0
    ).

%!  bound_objects(+Task, +Object, -Objects) is det.
%   The objects whose features the task's roles bind: the object acted on, then the
%   task's other objects (the rolling pin and the table of roll_dough).
bound_objects(T, O, [O|Others]) :-
    findall(X, triple(T, rh:usesObject, X), Others).

feature_playing(Objects, Role, F) :-
    % from the role (few features play it), in the order of Objects: the object acted on first
    findall(O-F0, ( triple(F0, rh:hasRole, Role), triple(O, rh:hasFeature, F0), memberchk(O, Objects),
                    part_feature(O, F0) ), Found),
    member(O, Objects), member(O-F, Found).

%!  selected_part(+Object, -Part) is det.
%   The part of an object whose features the roles bind (a chest with several drawers): the
%   part named for the query (with_options/2, part(Name)), else the object's rh:defaultPart,
%   else none.  A feature with rh:ofPart plays its role for that part only; one without, for
%   the object whatever part is selected.  (The selection is a global of the query, set and
%   reset around it: the tables below never depend on it.)
selected_part(O, P) :-
    (   nb_current(robohow_part, X), X \== none, triple(O, rh:hasPart, X) -> P = X
    ;   triple(O, rh:defaultPart, D) -> P = D
    ;   P = none
    ).

part_feature(O, F) :-
    (   triple(F, rh:ofPart, FP) -> selected_part(O, FP) ; true ).

%!  with_options(+Options, :Goal) is semidet.
%   Goal with the query's part selected (Options: part(Name)).
with_options(Options, Goal) :-
    (   memberchk(part(PN), Options), PN \== '' -> iri(PN, P) ; P = none ),
    (   memberchk(robot(RN), Options), RN \== '' -> iri(RN, R) ; R = none ),
    setup_call_cleanup(( nb_setval(robohow_part, P), nb_setval(robohow_robot, R) ), Goal,
                       ( nb_setval(robohow_part, none), nb_setval(robohow_robot, none) )).

%!  action_template(+Action, -Template) is det.
%   The action's template, or on the query's robot (with_options/2, robot(Name)) a template
%   that replaces it (rh:replacesTemplate) and whose robot frames the robot all defines: a
%   hand with a frame of its own for how it meets a lid (robot/lift).  Without a robot, or
%   on one without those frames, the action's own template.
action_template(A, Tpl) :-
    triple(A, rh:hasTemplate, Own),
    (   nb_current(robohow_robot, R), R \== none,
        triple(V, rh:replacesTemplate, Own), robot_defines_frames(R, V)
    ->  Tpl = V
    ;   Tpl = Own
    ).

robot_defines_frames(R, Tpl) :-
    forall(( triple(Tpl, rh:requiresRole, Role), triple(Role, rdf:type, rh:'RobotFrameRole') ),
           ( triple(R, rh:hasFrame, F), triple(F, rh:aliasOf, Role) )).

option_activity(T, Options, Act) :-
    (   memberchk(placement(PN), Options) -> activity(T, PN, Act0) ; Act0 = T ),
    (   memberchk(robot(RN), Options), RN \== '' -> iri(RN, R), Act = for(Act0, R) ; Act = Act0 ).

%   the activity as robot R does it
for_robot(for(A, _), R, for(A, R)) :- !.
for_robot(A, R, for(A, R)).

%!  role_path(+X, +Role, -Path) is nondet.
%   Path of used things from X to a primitive spec that binds Role (entering only what
%   requires the role: rh:requiresRole is inferred along rh:uses).
role_path(X, Role, [X]) :- triple(X, rh:bindsRole, Role).
role_path(X, Role, [X|Path]) :- uses(X, Y), triple(Y, rh:requiresRole, Role), role_path(Y, Role, Path).

% ------------------------------------------------------------------------------------------
% feasibility
% ------------------------------------------------------------------------------------------
%!  action_verdict(+Task, +Object, +Robot, -Name, -Missing) is nondet.
%   For every primitive action of Task (IRIs), Missing lists the explanation chains of
%   what Robot lacks for it and what Object does not provide.  A chain is a list:
%   uses(Path) (the used things, from the action down), then needs(C) and the steps of
%   lacking/3, or no_feature(Object, Role), or what the physics will need of the object
%   (part_motion_problem/4, grasp_problem/5).
action_verdict(Act, O, R, Name, Missing) :-
    primitive_action(Act, Name, A),
    activity_task(Act, T),
    bound_objects(T, O, Objects),
    roles_played(Objects, Played),
    findall(Role, ( feature_role_of(A, Role), \+ ord_memberchk(Role, Played) ), Unbound),
    findall(C, ( lacking_requirement(A, R, C), \+ scene_provides(Objects, C) ), Lacking),
    findall(Len-Chain, missing_chain(T, O, R, A, Lacking, Unbound, Len, Chain), LCs),
    shortest_per_end(LCs, Explained),
    unexplained(O, R, A, Lacking, Unbound, Explained, Rest),
    append(Explained, Rest, Missing).

%!  scene_provides(+Objects, +Cap) is semidet.
%   One of the task's objects brings what gives Cap: a camera fixed above a table
%   (rh:overheadCamera) gives Vision whatever robot works there.
scene_provides(Objects, C) :-
    member(O, Objects), triple(O, rh:overheadCamera, Cam),
    triple(C, rh:providedByComponent, K), triple(Cam, rdf:type, K), !.

missing_chain(_T, _O, R, A, Lacking, _Unbound, Len, Chain) :-
    member(C, Lacking),
    capability_chain(A, R, C, Len, Chain).
missing_chain(_T, O, _R, A, _Lacking, Unbound, Len, [uses(Path), no_feature(O, Role)]) :-
    member(Role, Unbound),
    role_path(A, Role, Path),
    length(Path, Len).
missing_chain(T, O, _R, A, _Lacking, _Unbound, 1, [uses([A]), Problem]) :-
    part_motion_problem(T, O, A, Problem).
missing_chain(T, O, R, A, _Lacking, _Unbound, 1, [uses([A]), Problem]) :-
    grasp_problem(T, O, R, A, Problem).
missing_chain(T, O, R, A, _Lacking, _Unbound, 1, [uses([A]), Problem]) :-
    work_surface_problem(T, O, R, A, Problem).

%!  work_surface_problem(+Task, +Object, +Robot, +Action, -Problem) is semidet.
%   An object that rests on a support (rh:restsOn: the dough on its table) is worked on where
%   the robot's tool works on a table top (rh:workSurfaceRegion: where the scene puts the
%   robot); a robot without one cannot be placed at the table: no_work_surface(Object,
%   Support, Robot), told at the task's first action.
work_surface_problem(T, O, R, A, no_work_surface(X, S, R)) :-
    triple(T, rh:hasAction, A),
    \+ ( triple(T, rh:hasAction, B), lit(B, rh:actionIndex, IB), lit(A, rh:actionIndex, IA), IB < IA ),
    bound_objects(T, O, Objects),
    member(X, Objects), triple(X, rh:restsOn, S),
    \+ triple(R, rh:workSurfaceRegion, _), !.

%!  capability_chain(+X, +Robot, +C, -Len, -Chain) is nondet.
%   The capability C that X needs (through what it uses) and Robot lacks, explained.
capability_chain(X, R, C, Len, [uses(Path), needs(C)|Why]) :-
    need(X, C, Path),
    lacking(R, C, Why),
    length(Path, Len).

%   the capabilities X needs (directly or not) that the robot does not have
lacking_requirement(X, R, C) :- requires(X, C), \+ has_capability(R, C).

%   the feature roles an action needs bound, and the roles some feature of the objects
%   plays: both follow from the knowledge base alone
:- table feature_role_of/2.
feature_role_of(A, Role) :-
    triple(A, rh:requiresRole, Role), triple(Role, rdf:type, rh:'FeatureRole').

roles_played(Objects, Roles) :-  % (not tabled: it depends on the selected part)
    findall(Role, ( member(O, Objects), triple(O, rh:hasFeature, F), triple(F, rh:hasRole, Role),
                    part_feature(O, F) ), Rs),
    sort(Rs, Roles).

%!  unexplained(+O, +R, +A, +Lacking, +Unbound, +Chains, -More) is det.
%   The verdict must not depend on finding a path: a lacking requirement or an unbound role
%   that no chain mentions (say, a capability asserted on the robot without its
%   prerequisites) still makes the action infeasible, explained from the action itself.
unexplained(O, R, A, Lacking, Unbound, Chains, More) :-
    findall(X, ( member(Chain, Chains), sub_term(Step, Chain), mentioned(Step, X) ), Xs0),
    sort(Xs0, Mentioned),
    findall(C, ( member(C, Lacking), \+ ord_memberchk(C, Mentioned) ), Cs0), sort(Cs0, Cs),
    findall([uses([A]), needs(C)|Why],
            ( member(C, Cs), \+ ( member(D, Cs), D \== C, requires(D, C) ), once(lacking(R, C, Why)) ),
            CapChains),
    findall([uses([A]), no_feature(O, Role)],
            ( member(Role, Unbound), \+ ord_memberchk(Role, Mentioned) ),
            RoleChains),
    append(CapChains, RoleChains, More).

mentioned(needs(X), X).
mentioned(no_feature(_, X), X).
mentioned(X-_, X) :- atom(X).  % an alternative of none_of/1

%!  part_motion_problem(+Task, +Object, +Action, -Problem) is nondet.
%   What the physics will need of the object for an action that moves a part (generic, from
%   the action's knowledge): the part carrying the feature of rh:movesPartOf moves on a joint
%   (no_moving_joint(Link) else), of the type rh:requiresJointType says (a straight pull
%   needs a prismatic joint, a swing a revolute one: wrong_joint_type(Joint, Type)), whose
%   range covers rh:requiresTravel (beyond_limit(Joint, Range, Travel): a drawer that opens
%   5 cm cannot be pulled 20 cm).
part_motion_problem(T, O, A, Problem) :-
    triple(A, rh:movesPartOf, Role),
    bound_objects(T, O, Objects),
    once(feature_playing(Objects, Role, F)),  % (a missing feature is reported as such)
    triple(F, rh:locatedIn, Link),
    (   moving_joint(Link, J)
    ->  (   triple(A, rh:requiresJointType, JT), \+ triple(J, rdf:type, JT)
        ->  Problem = wrong_joint_type(J, JT)
        ;   lit(A, rh:requiresTravel, Travel), lit(J, rh:upperLimit, Up), lit(J, rh:lowerLimit, Lo),
            Range is Up - Lo, Travel > Range + 1.0e-9
        ->  Problem = beyond_limit(J, Range, Travel)
        )
    ;   Problem = no_moving_joint(Link)
    ).

joint_kind(J, K) :-
    member(Local, ['PrismaticJoint', 'RevoluteJoint', 'FixedJoint']), rdf_global_id(rh:Local, K),
    triple(J, rdf:type, K), !.

gripper_opening(R, M) :-
    triple(R, rh:hasComponent, G), triple(G, rdf:type, rh:'Gripper'), lit(G, rh:maxOpening, M).

%!  grasp_problem(+Task, +Object, +Robot, +Action, -Problem) is nondet.
%   The handle an action grasps (the link of the feature of rh:graspsRole, its rh:thickness)
%   must fit in the robot's widest gripper (rh:maxOpening) with 1 cm to spare:
%   too_thick(Link, Thickness, Robot, Opening).  A robot whose grippers give no opening is
%   not judged here.
grasp_problem(T, O, R, A, too_thick(Link, Th, R, Max)) :-
    triple(A, rh:graspsRole, Role),
    bound_objects(T, O, Objects),
    once(feature_playing(Objects, Role, F)),
    triple(F, rh:locatedIn, Link), lit(Link, rh:thickness, Th),
    findall(M, gripper_opening(R, M), Ms), max_list(Ms, Max),
    number(Max),
    Th > Max - 0.01.

%   the first movable joint from a link up towards the root (fixed joints carry along)
moving_joint(Link, J) :-
    triple(Link, rh:movedByJoint, J0),
    (   triple(J0, rdf:type, rh:'FixedJoint')
    ->  triple(J0, rh:parentLink, Parent), moving_joint(Parent, J)
    ;   J = J0
    ).

%   The same missing need is reached along many paths (every constraint that uses the
%   behaviour): keep the shortest path for each distinct end of chain, in first-found order.
shortest_per_end(LCs, Chains) :-
    findall(End-(Len-Chain), ( member(Len-Chain, LCs), chain_end(Chain, End) ), Keyed),
    firsts(Keyed, Ends),
    findall(Chain,
            ( member(End, Ends),
              aggregate_all(min(L), member(End-(L-_), Keyed), Min),
              once(member(End-(Min-Chain), Keyed)) ),
            Chains).

chain_end([uses(_)|Rest], Rest).

firsts(Keyed, Ends) :- pairs_keys(Keyed, Ks), list_to_set(Ks, Ends).

%!  platform_missing(+Robot, -Chain) is nondet.
%   What the platform itself needs whatever it does (a legged robot needs Balance).
platform_missing(R, [needs(C)|Why]) :-
    direct_requirement(R, C),
    \+ has_capability(R, C),
    lacking(R, C, Why).

%!  feasible(+Task, +Object, +Robot, -Verdict) is det.
%   Verdict = verdict(Feasible, PlatformChains, [action(Name, Missing), ...]).
feasible(T0, O, R, verdict(Feasible, Platform, Actions)) :-
    for_robot(T0, R, T),
    findall(C, platform_missing(R, C), Platform),
    findall(action(N, M), action_verdict(T, O, R, N, M), Actions),
    (   Platform == [], forall(member(action(_, M), Actions), M == [])
    ->  Feasible = true ; Feasible = false ).

% ------------------------------------------------------------------------------------------
% JSON answers for Python
% ------------------------------------------------------------------------------------------
%   The answers are json/1 terms (json([Key=Value, ...]), lists, atoms and strings, numbers,
%   @(true) and @(false)), written compactly here: library(http/json)'s pretty-printing
%   writer took half of a feasibility query's time.
to_json(Term, String) :- with_output_to(string(String), emit(Term)).

emit(json(Pairs)) :- !, put_char('{'), emit_pairs(Pairs), put_char('}').
emit(@(Constant)) :- !, write(Constant).
emit(List) :- is_list(List), !, put_char('['), emit_items(List), put_char(']').
emit(N) :- number(N), !, write(N).
emit(Text) :- emit_string(Text).

emit_pairs([]).
emit_pairs([K=V|T]) :- emit_string(K), put_char(':'), emit(V), ( T == [] -> true ; put_char(','), emit_pairs(T) ).

emit_items([]).
emit_items([X|T]) :- emit(X), ( T == [] -> true ; put_char(','), emit_items(T) ).

%   json_write_string/2 is library(http/json)'s own string writer (in C; escapes as JSON)
emit_string(Text) :- current_output(Out), json:json_write_string(Out, Text).

args_iris(TaskN, ObjN, T, O) :-
    iri(TaskN, T),
    (   ObjN == '' -> triple(T, rh:defaultObject, O) ; iri(ObjN, O) ).

feasibility_json(TaskN, ObjN, RobotN, JSON) :- feasibility_json(TaskN, ObjN, RobotN, '', JSON).

feasibility_json(TaskN, ObjN, RobotN, Options, JSON) :-
    args_iris(TaskN, ObjN, T, O), iri(RobotN, R), option_activity(T, Options, Act),
    with_options(Options, verdict_json(Act, O, R, J)),
    to_json(J, JSON).

verdict_json(Act, O, R, json([task=TN, object=ON, robot=RN, feasible = @(F),
                            platform=PJ, actions=AJ])) :-
    activity_task(Act, T),
    name_of(T, TN), name_of(O, ON), name_of(R, RN),
    feasible(Act, O, R, verdict(F, Platform, Actions)),
    maplist(chain_json, Platform, PJ),
    maplist(action_json, Actions, AJ).

action_json(action(N, Missing), json([name=N, feasible = @(F), missing=MJ])) :-
    ( Missing == [] -> F = true ; F = false ),
    maplist(chain_json, Missing, MJ).

chain_json(Chain, Steps) :-
    (   foldl(step_json, Chain, Steps, []) -> true
    ;   throw(error(robohow_unwritable_chain(Chain), _)) ).

% a chain step becomes one or more JSON step objects (a uses path becomes one per node)
step_json(uses(Path), Out, Tail) :- !,
    foldl(node_json, Path, Out, Tail).
step_json(needs(C), [json([step=needs, capability=CN])|T], T) :- name_of(C, CN).
step_json(none_of(Branches), [json([step=none_of, branches=BJ])|T], T) :-
    maplist(branch_json, Branches, BJ).
step_json(no_component(R, K), [json([step=no_component, robot=RN, component=KN, comment=Cm])|T], T) :-
    name_of(R, RN), name_of(K, KN), comment_of(K, Cm).
step_json(framework_lacks(F, X), [json([step=framework_lacks, framework=FN, lacks=XN])|T], T) :-
    name_of(F, FN), name_of(X, XN).
step_json(no_control_framework(R), [json([step=no_control_framework, robot=RN])|T], T) :-
    name_of(R, RN).
step_json(no_feature(O, Role), [json([step=no_feature, object=ON, role=RoN, comment=Cm])|T], T) :-
    name_of(O, ON), name_of(Role, RoN), comment_of(Role, Cm).
step_json(beyond_limit(J, Range, Travel), [json([step=beyond_limit, joint=JN, range=Range, travel=Travel])|T], T) :-
    name_of(J, JN).
step_json(wrong_joint_type(J, JT), [json([step=wrong_joint_type, joint=JN, has=HN, needs=NN])|T], T) :-
    name_of(J, JN), name_of(JT, NN),
    (   joint_kind(J, K) -> name_of(K, HN) ; HN = unknown ).
step_json(no_moving_joint(L), [json([step=no_moving_joint, link=LN])|T], T) :-
    name_of(L, LN).
step_json(too_thick(L, Th, R, Max), [json([step=too_thick, link=LN, thickness=Th, robot=RN, opening=Max])|T], T) :-
    name_of(L, LN), name_of(R, RN).
step_json(no_work_surface(X, S, R), [json([step=no_work_surface, object=XN, support=SN, robot=RN])|T], T) :-
    name_of(X, XN), name_of(S, SN), name_of(R, RN).
step_json(not_derived(R, C), [json([step=not_derived, robot=RN, capability=CN])|T], T) :-
    name_of(R, RN), name_of(C, CN).

branch_json(A-Whys, json([capability=AN, reasons=RJ])) :-
    name_of(A, AN), maplist(chain_json, Whys, RJ).

node_json(X, [json([step=uses, kind=K, name=N])|T], T) :-
    node_kind(X, K), program_name(X, N).

comment_of(X, C) :-
    (   rdf(X, rdfs:comment, S^^_) -> C = S
    ;   rdf(X, rdfs:comment, S@_) -> C = S
    ;   C = "" ).

%   the most telling class of a used thing, for the explanation (first match)
:- table node_kind/2, comment_of/2.
node_kind(X, K) :-
    (   kind_of(Class, K0), triple(X, rdf:type, Class) -> K = K0 ; K = thing ).

kind_of(rh:'Action', action).
kind_of(rh:'Platform', platform).
kind_of(rh:'ConstraintTemplate', template).
kind_of(rh:'ConstraintSpec', constraint).
kind_of(rh:'MonitorSpec', monitor).
kind_of(rh:'ExpressionSpec', expression).
kind_of(rh:'PrimitiveSpec', primitive).
kind_of(rh:'Behaviour', behaviour).
kind_of(rh:'ExpressionType', expression_type).
kind_of(rh:'Role', role).
kind_of(rh:'MonitoredVariable', variable).
kind_of(rh:'ExternalVariable', external_variable).
kind_of(rh:'Activity', activity).

matrix_json(TaskN, ObjN, JSON) :- matrix_json(TaskN, ObjN, '', JSON).

matrix_json(TaskN, ObjN, Options, JSON) :-
    args_iris(TaskN, ObjN, T, O), option_activity(T, Options, Act),
    findall(R, ( named(robot, RN), iri(RN, R) ), Rs0), sort(Rs0, Rs),
    with_options(Options, maplist(verdict_json(Act, O), Rs, Vs)),
    to_json(Vs, JSON).

actions_json(TaskN, ObjN, JSON) :- actions_json(TaskN, ObjN, '', JSON).

actions_json(TaskN, ObjN, Options, JSON) :-
    args_iris(TaskN, ObjN, T, O), option_activity(T, Options, Act),
    name_of(T, TN), name_of(O, ON),
    with_options(Options,
        findall(json([name=N, action=AN, requires=Caps, roles=Roles, bound=Bound]),
                ( primitive_action(Act, N, A), name_of(A, AN),
                  findall(CN, ( requires(A, C), name_of(C, CN) ), Caps0), sort(Caps0, Caps),
                  findall(RoN, ( triple(A, rh:requiresRole, Ro), name_of(Ro, RoN) ), Ro0), sort(Ro0, Roles),
                  action_bindings(T, O, A, Bound) ),
                Actions)),
    to_json(json([task=TN, object=ON, actions=Actions]), JSON).

action_bindings(T, O, A, Bound) :-
    bound_objects(T, O, Objects),
    findall(json([role=RN, feature=FN, frame=Frame]),
            ( triple(A, rh:requiresRole, Role), triple(Role, rdf:type, rh:'FeatureRole'),
              feature_playing(Objects, Role, F), name_of(Role, RN), name_of(F, FN),
              feature_frame(F, Frame) ),
            Bound0),
    sort(Bound0, Bound).

% ------------------------------------------------------------------------------------------
% spec emission: templates bound to an object -> task-language program (JSON)
% ------------------------------------------------------------------------------------------
lit(X, P, V) :- rdf(X, P, V^^_).

lang_name(X, N) :- rdf(X, rh:languageName, S^^_), atom_string(N, S).

optional_pairs(X, Keys, Pairs) :-
    findall(K=V, ( member(K, Keys), iri(K, P), lit(X, P, V) ), Pairs).

order_key(X, K-N) :-
    ( rdf(X, rh:order, K^^_) -> true ; K = 0 ),
    program_name(X, N).

sorted_by_order(Xs, Sorted) :-
    map_list_to_pairs(order_key, Xs, Keyed), keysort(Keyed, S), pairs_values(S, Sorted).

%!  feature_frame(+Feature, -Frame) is det.
%   The program frame of a feature: <object scene name>/<link name>.
feature_frame(F, Frame) :-
    triple(O, rh:hasFeature, F), rdf(O, rh:sceneName, Scene^^_),
    triple(F, rh:locatedIn, L), rdf(L, rh:linkName, Link^^_),
    atomic_list_concat([Scene, '/', Link], Frame).

coord(X, P, V) :- ( iri(P, PI), rdf(X, PI, V^^_) -> true ; V = none ).
zero_if_none(none, 0.0) :- !.
zero_if_none(V, V).

%!  entity(+Objects, +Primitive, -Frame, -EntityJSON) is det.
%   The rules of VOCABULARY.md: a robot-frame or world role takes the primitive's own
%   coordinates; a feature role takes the feature's, offset by the primitive's
%   coordinates when it gives some (then its direction is the primitive's), with the
%   direction reversed when rh:reversed is true.
entity(Objects, Prim, Frame, Entity) :-
    triple(Prim, rh:entityType, ET), lang_name(ET, Type),
    triple(Prim, rh:bindsRole, Role),
    maplist(coord(Prim), [x, y, z], XYZ), maplist(coord(Prim), [dx, dy, dz], DXYZ),
    (   triple(Role, rdf:type, rh:'FeatureRole')
    ->  once(feature_playing(Objects, Role, F)),
        feature_frame(F, Frame),
        maplist(coord(F), [x, y, z], A0), maplist(zero_if_none, A0, Anchor),
        (   gives_coordinates(XYZ, DXYZ)
        ->  maplist(zero_if_none, XYZ, Offset), maplist(plus_float, Anchor, Offset, Origin),
            Direction = DXYZ
        ;   Origin = Anchor,
            maplist(coord(F), [dx, dy, dz], D0),
            (   lit(Prim, rh:reversed, true) -> maplist(negate, D0, Direction) ; Direction = D0 )
        )
    ;   lang_name(Role, Frame), Origin = XYZ, Direction = DXYZ
    ),
    entity_json(Type, Origin, Direction, Entity).

gives_coordinates(XYZ, DXYZ) :- member(V, XYZ), V \== none, ! ; member(V, DXYZ), V \== none, !.
plus_float(A, B, C) :- C is A + B.
negate(A, B) :- ( A =:= 0 -> B = 0.0 ; B is -A ).  % no -0.0 in the program

entity_json(point, [X, Y, Z], _, json([type=point, x=X, y=Y, z=Z])) :- !.
entity_json(versor, _, [X, Y, Z], json([type=versor, x=X, y=Y, z=Z])) :- !.
entity_json(line, O, D, json([type=line, origin=O, direction=D])) :- !.
entity_json(Type, O, D, json([type=Type, origin=O, normal=D])).

%!  expression_entry(+Objects, +Expr, -ExprEntry, -PrimitiveEntries) is det.
expression_entry(_, E, Name-json([type=joint, joint=Sel]), []) :-
    triple(E, rh:expressionType, rh:joint_value), !,
    program_name(E, Name), lit(E, rh:jointSelector, Sel).
expression_entry(Objects, E, Name-json([type=Type, p1=N1, p2=N2]), [N1-P1, N2-P2]) :-
    program_name(E, Name),
    triple(E, rh:expressionType, ET), lang_name(ET, Type),
    triple(E, rh:p1, Pr1), triple(E, rh:p2, Pr2),
    program_name(Pr1, N1), program_name(Pr2, N2),
    entity(Objects, Pr1, F1, En1), entity(Objects, Pr2, F2, En2),
    P1 = json([object_frame=F1, entity=En1]),
    P2 = json([object_frame=F2, entity=En2]).

constraint_entry(C, Name-json([expression=EN, behaviour=BN|Rest]), E) :-
    program_name(C, Name),
    triple(C, rh:onExpression, E), program_name(E, EN),
    triple(C, rh:behaviour, B), lang_name(B, BN),
    optional_pairs(C, [target, velocity, force, lower, upper, specification, weight], Opt),
    (   triple(C, rh:trajectory, Tr)
    ->  lit(Tr, rh:maxVelocity, MV), lit(Tr, rh:maxAcceleration, MA),
        append(Opt, [trajectory=json([type=trapezoidal, max_velocity=MV, max_acceleration=MA])], Rest)
    ;   Rest = Opt
    ).

%!  monitor_entries(+Scene, +Monitor, -Entries, -Expressions) is det.
%   The monitor's program entry, then those of the monitors a composite lists (all of /
%   any of), recursively: a composite's members are program monitors that the task does
%   not list, so that only the composite's event is raised.
monitor_entries(Scene, M, [Name-json([type=Kind, monitors=MemberNames, event=Ev])|MemberEntries], Exprs) :-
    composite_members(M, Kind, Members), !,
    program_name(M, Name), lit(M, rh:event, Ev),
    maplist(program_name, Members, MemberNames),
    maplist(monitor_entries(Scene), Members, Lists, ExprLists),
    append(Lists, MemberEntries), append(ExprLists, Exprs).
monitor_entries(Scene, M, [Entry], Exprs) :-
    monitor_entry(Scene, M, Entry, Exprs).

composite_members(M, Kind, Members) :-
    (   findall(X, triple(M, rh:allOf, X), Xs), Xs \== [] -> Kind = all
    ;   findall(X, triple(M, rh:anyOf, X), Xs), Xs \== [], Kind = any
    ),
    sorted_by_order(Xs, Members).

monitor_entry(Scene, M, Name-json([event=Ev, comparison=Cmp|Rest]), Exprs) :-
    program_name(M, Name),
    lit(M, rh:event, Ev),
    triple(M, rh:comparison, CI), lang_name(CI, Cmp),
    (   triple(M, rdf:type, rh:'ExpressionMonitorSpec')
    ->  triple(M, rh:onExpression, E), program_name(E, EN),
        triple(M, rh:variable, VI), lang_name(VI, Var),
        Kind = [type=expression, expression=EN, variable=Var], Exprs = [E]
    ;   triple(M, rh:externalVariable, XI), lang_name(XI, Pattern),
        atomic_list_concat(Parts, '{object}', Pattern), atomic_list_concat(Parts, Scene, Var),
        Kind = [type=external, variable=Var], Exprs = []
    ),
    optional_pairs(M, [lower, upper, value, tolerance], Bounds),
    append(Kind, Bounds, Rest).

%!  monitor_target(+Monitor, +Action, +Next, +NSteps, +Steps, -State) is semidet.
%   Where the monitor's event leads from the state of Action: the state of the action it
%   rh:leadsTo (a branch, or a loop back: the first state of that action), else by its
%   outcome: proceed (Next), fail, finish, or leave (the state after the last state of the
%   activity that has Action: out of a loop that a skill's states form).  A program of one
%   action alone has no state to lead to: there rh:leadsTo is as proceed.
monitor_target(X, _A, Next, _NSteps, Steps, To) :-
    triple(X, rh:leadsTo, B), !,
    (   once(member(step(J, _, B), Steps)) -> format(atom(To), 'S.~d', [J])
    ;   To = Next  % the program of one action alone (spec --action): as proceed
    ).
monitor_target(X, A, _Next, NSteps, Steps, To) :-
    triple(X, rh:outcome, rh:leave), !,
    once(triple(K, rh:hasAction, A)),
    aggregate_all(max(J), ( member(step(J, _, B), Steps), triple(K, rh:hasAction, B) ), Last),
    (   Last < NSteps -> J1 is Last + 1, format(atom(To), 'S.~d', [J1]) ; To = success ).
monitor_target(X, _A, Next, _NSteps, _Steps, To) :-
    triple(X, rh:outcome, Out), outcome_target(Out, Next, To).

outcome_target(Outcome, Next, To) :-
    rdf_global_id(rh:Local, Outcome), outcome_local(Local, Next, To).
outcome_local(proceed, Next, Next).
outcome_local(fail, _, failure).
outcome_local(finish, _, success).

%!  spec_program(+Task, +Object, +Only, -ProgramJSON) is det.
%   Only is '' for the whole task, or the name of one of its primitive actions: the
%   program of that action alone (one state, which ends in success when the action's
%   template says proceed).
spec_program(Act, O, Only, json([robohow=1, name=Name, description=Desc,
                         primitives=json(Prims), expressions=json(Exprs),
                         constraints=json(Cons), monitors=json(Mons),
                         tasks=json(Tasks), states=json(States),
                         initial='S.1', success=[success], failure=[failure]])) :-
    activity_task(Act, T),
    program_name(T, TN),
    ( lit(T, rh:description, Desc) -> true ; Desc = "" ),
    rdf(O, rh:sceneName, Scene0^^_), atom_string(Scene, Scene0),
    bound_objects(T, O, Objects),
    (   Only == ''
    ->  findall(N-A, primitive_action(Act, N, A), Steps), Name = TN,
        ( triple(T, rh:repeatUntil, Repeat) -> true ; Repeat = none ),
        % a repeated task loops over its own actions, not over what the placement put first
        own_activity(Act, OwnAct),
        primitive_actions(Act, All), primitive_actions(OwnAct, Own), length(All, LA), length(Own, LO),
        % the round starts at the task's rh:repeatFrom action (what comes before runs once),
        % else at its own first action
        (   triple(T, rh:repeatFrom, RA), nth1(J, Steps, _-RA) -> First = J
        ;   First is LA - LO + 1
        )
    ;   primitive_action(Act, Only, A1), Steps = [Only-A1], Repeat = none, First = 1,
        atomic_list_concat([TN, '_', Only], Name)
    ),
    length(Steps, NSteps),
    findall(step(I, N, A), nth1(I, Steps, N-A), Indexed),
    % a repeated round runs at most rh:maxRepeats times: its first state (entered once before
    % each round) entered once more raises repeats, after its monitors: a round that reached
    % the goal still succeeds
    (   Repeat \== none, lit(T, rh:maxRepeats, MR) -> MaxEntries = MR ; MaxEntries = none ),
    foldl(step_entries(Scene-Objects, NSteps, Repeat-First-MaxEntries, Indexed), Indexed,
          acc([], [], [], [], []), acc(ExprNodes, ConsL, MonsL, TasksL, StatesL)),
    list_to_set(ExprNodes, ExprSet),
    foldl(add_expression(Objects), ExprSet, []-[], ExprPairs-PrimPairs),
    unique_entries(PrimPairs, Prims),
    unique_entries(ExprPairs, Exprs),
    unique_entries(ConsL, Cons),
    unique_entries(MonsL, Mons),
    reverse(TasksL, Tasks), reverse(StatesL, States).

add_expression(Objects, E, Es0-Ps0, Es-Ps) :-
    expression_entry(Objects, E, EE, PEs), append(Es0, [EE], Es), append(Ps0, PEs, Ps).

%   entries in first-seen order; one key twice with different values is an error of the KB
unique_entries(Pairs, Entries) :- dedup_pairs(Pairs, [], Entries).

dedup_pairs([], _, []).
dedup_pairs([K-V|Ps], Seen, Out) :-
    (   memberchk(K-V0, Seen)
    ->  (   V0 == V -> Out = Rest
        ;   throw(error(kb_conflict(K, V0, V), _)) )
    ;   Out = [K=V|Rest]
    ),
    dedup_pairs(Ps, [K-V|Seen], Rest).

%!  template_part(+Template, -Part) is multi.
%   The template itself and the templates it includes (rh:includesTemplate, one level):
%   their constraints, monitors, traced expressions, held objects and force tare are the
%   template's (a two-handed variant is its one-handed template and the second hand's).
template_part(Tpl, Tpl).
template_part(Tpl, Part) :- triple(Tpl, rh:includesTemplate, Part).

step_entries(Scene-Objects, NSteps, Repeat-First-MaxEntries, Indexed, step(I, TaskName, A),
             acc(E0, C0, M0, T0, S0), acc(E, C, M, [TaskName=TaskJ|T0], [StateName=StateJ|S0])) :-
    action_template(A, Tpl),
    % (each once: a part and the template may share one)
    findall(X, ( template_part(Tpl, T), triple(T, rh:hasConstraint, X) ), Cs0), list_to_set(Cs0, Cs00), sorted_by_order(Cs00, Cs),
    findall(X, ( template_part(Tpl, T), triple(T, rh:hasMonitor, X) ), Ms0), list_to_set(Ms0, Ms00), sorted_by_order(Ms00, Ms1),
    ( Repeat \== none, I =:= First -> append(Ms1, [Repeat], Ms) ; Ms = Ms1 ),
    maplist(constraint_entry, Cs, CEs, CExprs),
    maplist(monitor_entries(Scene), Ms, MELists, MExprLists),
    findall(X, ( template_part(Tpl, T), triple(T, rh:tracesExpression, X) ), Traced0), list_to_set(Traced0, Traced),
    append([CExprs, Traced|MExprLists], StepExprs),
    append(E0, StepExprs, E),
    append(MELists, MEs),
    append(C0, CEs, C), append(M0, MEs, M),
    % the levels of the task, safety > primary > auxiliary (empty ones left out but primary)
    findall(Lv=Names,
            ( member(Lv, [safety, primary, auxiliary]),
              findall(CN, ( member(X, Cs), triple(X, rh:level, LI), lang_name(LI, Lv), program_name(X, CN) ), Names),
              ( Names \== [] -> true ; Lv == primary ) ),
            Levels),
    maplist(program_name, Ms, MonNames),  % the task raises its own monitors' events only
    % what a legged robot stands on in this state (the platform's balance follows it)
    (   triple(Tpl, rh:supportPhase, Ph), lang_name(Ph, PhN), PhN \== double
    ->  Support = [support=PhN] ; Support = [] ),
    % the force sensor's reading at the task's start is its zero (a held tool's weight)
    ( template_part(Tpl, TT), lit(TT, rh:taresForceSensor, true) -> Tare = [tare_force= @(true)] ; Tare = [] ),
    % the object whose feature plays the template's rh:holdsRole is in the hand: its frames
    % move with the tool
    findall(HS, ( template_part(Tpl, HT), triple(HT, rh:holdsRole, HR), feature_playing(Objects, HR, HF), triple(HO, rh:hasFeature, HF),
                  rdf(HO, rh:sceneName, HS0^^_), atom_string(HS, HS0) ), Held0),
    sort(Held0, Held),
    ( Held \== [] -> Holds = [holds=Held] ; Holds = [] ),
    append([Levels, [monitors=MonNames], Support, Tare, Holds], TaskFields), TaskJ = json(TaskFields),
    % the state: next state on proceed, failure on fail, success on finish
    format(atom(StateName), 'S.~d', [I]),
    (   I < NSteps -> I1 is I + 1, format(atom(Next), 'S.~d', [I1])
    ;   Repeat \== none -> format(atom(Next), 'S.~d', [First])
    ;   Next = success ),
    findall(Ev=To,
            ( member(X, Ms), lit(X, rh:event, Ev), monitor_target(X, A, Next, NSteps, Indexed, To) ),
            Transitions0),
    (   MaxEntries \== none, I =:= First
    ->  append(Transitions0, [repeats=failure], Transitions), Bound = [max_entries=MaxEntries]
    ;   Transitions = Transitions0, Bound = []
    ),
    lit(A, rh:timeout, Timeout),
    (   lit(A, rh:helpRequest, H0)  % what to ask when the state fails, {object} named
    ->  atomic_list_concat(HParts, '{object}', H0), atomic_list_concat(HParts, Scene, Help0),
        Help = [help=Help0]
    ;   Help = []
    ),
    append([[task=TaskName, timeout=Timeout, transitions=json(Transitions)], Help, Bound], StateFields),
    StateJ = json(StateFields).

spec_json(TaskN, ObjN, JSON) :- spec_json(TaskN, ObjN, '', JSON).

spec_json(TaskN, ObjN, Only, JSON) :- spec_json(TaskN, ObjN, Only, '', JSON).

spec_json(TaskN, ObjN, Only, Options, JSON) :-
    args_iris(TaskN, ObjN, T, O), option_activity(T, Options, Act),
    (   Only \== '', \+ primitive_action(Act, Only, _)
    ->  throw(error(robohow_unknown_action(TaskN, Only), _))
    ;   true
    ),
    (   with_options(Options, spec_program(Act, O, Only, P)) -> true
    ;   throw(error(robohow_cannot_bind(TaskN, ObjN),
                    context(spec_json/3, 'a template role has no feature of the object, or a template is incomplete')))
    ),
    to_json(P, JSON).

% ------------------------------------------------------------------------------------------
% a hand-written program on a platform: what its behaviours, expressions, variables and
% robot frames (by their task-language names) need
% ------------------------------------------------------------------------------------------
%!  program_feasibility_json(+Robot, +LanguageNames, -JSON) is det.
%   LanguageNames are the task-language names a program uses ("physical_interaction",
%   "line_point_distance", "FORCE", "robot/grip_force", "robot/tool", ...); names the KB
%   does not know are listed under "unknown" (the program validator has already accepted
%   them, so they need nothing the KB describes).
program_feasibility_json(RobotN, Names, JSON) :-
    iri(RobotN, R),
    findall(N, ( member(N0, Names), atom_string(N, N0), \+ language_thing(N, _) ), Unknown),
    findall(Len-Chain,
            ( member(N0, Names), atom_string(N, N0), language_thing(N, X),
              lacking_requirement(X, R, C), capability_chain(X, R, C, Len, Chain) ),
            LCs),
    shortest_per_end(LCs, Missing),
    findall(C, platform_missing(R, C), Platform),
    (   Missing == [], Platform == [] -> F = true ; F = false ),
    maplist(chain_json, Missing, MJ), maplist(chain_json, Platform, PJ),
    to_json(json([robot=RobotN, feasible = @(F), platform=PJ,
                  actions=[json([name=program, feasible = @(F), missing=MJ])],
                  unknown=Unknown]), JSON).

%   an external value of a program is named <object>/<value>; the KB names it {object}/<value>
language_thing(N, X) :-
    (   atom_string(N, S), rdf(X, rh:languageName, S^^_)
    ->  true
    ;   atomic_list_concat([_Object, Value], '/', N), Value \== '',
        atomic_list_concat(['{object}', Value], '/', Pattern), atom_string(Pattern, PS),
        rdf(X, rh:languageName, PS^^_)
    ).

% ------------------------------------------------------------------------------------------
% a platform's own safety constraints: what every program it runs includes
% ------------------------------------------------------------------------------------------
%!  platform_template(+Robot, -Template) is nondet.
%   The templates of the platform (rh:hasSafetyTemplate of the platform or of one of its
%   components; HermiT puts a class's template on each of its components).
platform_template(R, Tpl) :-
    (   triple(R, rh:hasSafetyTemplate, Tpl)
    ;   triple(R, rh:hasComponent, C), triple(C, rh:hasSafetyTemplate, Tpl)
    ).

%!  platform_spec_json(+Robot, -JSON) is det.
%   The platform's templates as a program fragment: primitives, expressions, constraints
%   with the level of each, and monitors whose events end a program in failure
%   (knowledge/reasoner.py merges it into every task and state of a program).  Their roles
%   are robot frames and the world only: no object is bound.
platform_spec_json(RobotN, JSON) :-
    iri(RobotN, R),
    findall(T, platform_template(R, T), Ts0), sort(Ts0, Tpls),
    exclude(phase_template, Tpls, Common),
    fragment_pairs(Common, CommonPairs),
    findall(PN, ( member(T, Tpls), triple(T, rh:supportPhase, P), lang_name(P, PN) ), PNs0), sort(PNs0, PNs),
    findall(PN=json(Pairs),
            ( member(PN, PNs),
              findall(T, ( member(T, Tpls), triple(T, rh:supportPhase, P), lang_name(P, PN) ), PTs),
              fragment_pairs(PTs, Pairs) ),
            Supports),
    findall(TN, ( member(Tpl, Tpls), name_of(Tpl, TN) ), TplNames),
    append([[robot=RobotN, templates=TplNames], CommonPairs, [supports=json(Supports)]], All),
    to_json(json(All), JSON).

%   a template of one support phase (rh:supportPhase: what the legged robot stands on)
phase_template(T) :- triple(T, rh:supportPhase, _).

%!  fragment_pairs(+Templates, -Pairs) is det.
%   The templates as a program fragment's fields (see platform_spec_json/2).
fragment_pairs(Tpls, [primitives=json(Prims), expressions=json(Exprs), constraints=json(Cons),
                      monitors=json(Mons), task_monitors=TaskMonitors, levels=json(Levels),
                      failure_events=Events]) :-
    findall(C, ( member(Tpl, Tpls), triple(Tpl, rh:hasConstraint, C) ), Cs0), sorted_by_order(Cs0, Cs1),
    list_to_set(Cs1, Cs),
    findall(M, ( member(Tpl, Tpls), triple(Tpl, rh:hasMonitor, M) ), Ms0), sorted_by_order(Ms0, Ms1),
    list_to_set(Ms1, Ms),
    maplist(constraint_entry, Cs, CEs, CExprs),
    maplist(monitor_entries(''), Ms, MELists, MExprLists), append(MELists, MEs),
    append([CExprs|MExprLists], Es0), list_to_set(Es0, Es),
    foldl(add_expression([]), Es, []-[], ExprPairs-PrimPairs),
    unique_entries(PrimPairs, Prims), unique_entries(ExprPairs, Exprs),
    unique_entries(CEs, Cons), unique_entries(MEs, Mons),
    findall(Lv=Names,
            ( member(Lv, [safety, primary, auxiliary]),
              findall(CN, ( member(X, Cs), triple(X, rh:level, LI), lang_name(LI, Lv), program_name(X, CN) ), Names) ),
            Levels),
    findall(Ev, ( member(M, Ms), lit(M, rh:event, Ev) ), Events),
    maplist(program_name, Ms, TaskMonitors).
