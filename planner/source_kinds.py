"""The perception sources a program calls for, registered by what they publish.

A monitor of the program that reads ``<object>/<variable>`` asks for a source that
publishes it.  The sources are made here from the knowledge base and registered in
:data:`SOURCES` by the variable's last name, so that the planner (``planner.plan``) names
none of them; a new sensed scenario adds its entry here:

* ``detected``: model-based recognition of the object through the robot's camera
  (``perception.source.RecognitionSource``: its texture's features, PnP);
* ``clear_views``: a dough's outline through the camera above the table it rests on
  (``perception.dough_source.DoughVisionSource``).

Each entry is ``make(kb, program, platform, model, obj) -> f(scene, truth) -> Source``
(``planner.runner.simulate`` adds the sources after the simulation's truth), or raises
CommandError naming what the knowledge base or the robot lacks.
"""
from __future__ import annotations

import math
from typing import Callable

import numpy as np

from planner.console import CommandError

__all__ = ["SOURCES", "perception_sources", "recognition_source", "dough_vision_source"]


def perception_sources(kb, program, platform, model, obj: str) -> list:
    """The sources for what the program's monitors read of the object ``model`` (by the
    names of :data:`SOURCES`, in their order)."""
    watched = {m.variable for m in program.monitors.values() if m.type == "external"}
    return [make(kb, program, platform, model, obj) for variable, make in SOURCES.items()
            if f"{model.scene_name}/{variable}" in watched]


def recognition_source(kb, program, platform, model, obj: str):
    """f(scene, truth) -> RecognitionSource: model-based recognition of ``obj`` through the
    robot's camera (the object's recognition model from the knowledge base), for a program
    that watches ``<object>/detected``.  CommandError when the robot has no camera or the
    object no recognition model."""
    from perception.recognition import PlanarModel, PlanarRecogniser, RecognitionModelError
    from perception.source import camera_intrinsics

    wanted = f"{model.scene_name}/detected"
    if platform.camera is None:
        raise CommandError(f"the program watches {wanted}, but {platform.name} has no camera with a "
                           "rh:cameraFrame to see it with")
    try:
        recognition_model = PlanarModel.from_kb(kb, obj)
    except RecognitionModelError as exc:
        raise CommandError(f"the program watches {wanted}, but {obj} cannot be recognised: {exc}") from None
    recogniser = PlanarRecogniser(recognition_model, camera_intrinsics(platform.camera))
    return _recognition_factory(model.scene_name, recogniser, platform.camera,
                                _refine_within(kb, obj, program, f"{model.scene_name}/estimate_range"))


def dough_vision_source(kb, program, platform, model, obj: str):
    """f(scene, truth) -> DoughVisionSource: the camera above the support the dough rests on
    (its support's rh:overheadCamera: rh:x, rh:y, rh:z from the work spot, looking straight
    down, image up away from the robot), the dough's known rh:volume.  CommandError when the
    knowledge base lacks one of them."""
    from ontology.kb import RH
    from perception.camera import CameraIntrinsics
    from sim.model_reader import ModelReader

    g = kb.graph
    support = RH[model.support]
    camera = g.value(support, RH.overheadCamera)
    if camera is None:
        raise CommandError(f"the program watches {model.scene_name}/clear_views, but {model.support} has no "
                           "rh:overheadCamera to see the dough with")
    r = ModelReader(g, kb.name(camera), "Camera", "camera", CommandError, kb=kb)
    offset = np.array(r.vec(r.iri, ("x", "y", "z")), float)
    w, h, vfov = r.number(r.iri, "imageWidth"), r.number(r.iri, "imageHeight"), r.number(r.iri, "verticalFieldOfView")
    if not (offset[2] > 0 and 16 <= w <= 4096 and 16 <= h <= 4096 and 0.05 < vfov < 3.0):
        raise CommandError(f"{kb.name(camera)}: needs rh:z > 0 above the top, rh:imageWidth and rh:imageHeight "
                           f"in 16-4096 px and rh:verticalFieldOfView in (0.05, 3) rad")
    intrinsics = CameraIntrinsics.from_vertical_fov(int(w), int(h), float(vfov))
    volume = r.number(RH[obj[3:] if obj.startswith("rh:") else obj], "volume", math.nan)

    def make(scene, truth):
        from perception.camera import Pose
        from perception.dough_source import OVERHEAD_ROTATION, DoughVisionSource
        from sim.camera import render_with_bodies

        body = scene.objects[model.scene_name]
        pose = Pose.of(body.centre + offset, OVERHEAD_ROTATION)
        own = [scene.robot.id] + [o.id for o in scene.objects.values() if getattr(o.model, "free_body", False)]

        def render():
            # near and far close around the table: the depth buffer must tell the dough's
            # height field 1 mm under the top from the top itself
            rgb, bodies = render_with_bodies(scene.world.client, pose.position, pose.rotation, intrinsics,
                                             near=0.2 * offset[2], far=3.0 * offset[2], shadow=False)
            return rgb, np.isin(bodies & 0xFFFFFF, own) & (bodies >= 0)

        def outline():
            o = body.outline()
            return {"major": o.major, "minor": o.minor, "circularity": o.circularity}

        return DoughVisionSource(model.scene_name, intrinsics, pose, render, table_height=float(body.centre[2]),
                                 volume=volume if volume > 0 else body.v0, truth=outline)
    return make


def _refine_within(kb, obj: str, program, variable: str) -> float:
    """How close the camera keeps re-estimating ``obj`` [m]: its ``rh:refineEstimateWithin``,
    else the tightest upper bound the program's monitors put on ``variable`` (the range
    the program waits for), else 0 (it looks as long as it gets closer)."""
    from ontology.kb import RH

    value = kb.graph.value(RH[obj[3:] if obj.startswith("rh:") else obj], RH.refineEstimateWithin)
    if value is not None:
        try:
            within = float(value.toPython())
        except (TypeError, ValueError):
            within = math.nan
        if not within >= 0:
            raise CommandError(f"{obj}'s rh:refineEstimateWithin must be a distance >= 0 [m], got {value}")
        return within
    bounds = [m.upper for m in program.monitors.values()
              if m.type == "external" and m.variable == variable and m.upper is not None]
    return min(bounds) if bounds else 0.0


def _recognition_factory(scene_name: str, recogniser, camera, refine_within: float):
    """f(scene, truth) -> RecognitionSource over the scene's robot camera and renderer."""
    def make(scene, truth):
        from perception.camera import Pose
        from perception.source import RecognitionSource, camera_intrinsics
        from sim.camera import housing_links, render

        intrinsics = camera_intrinsics(camera)
        body = scene.objects[scene_name]
        robot = scene.robot
        housing = housing_links(scene.world.client, robot.id,
                                robot.link_index[robot.description.frames[camera.frame].parent_link])

        def camera_pose():
            return Pose.of(*robot.frame_pose(camera.frame))

        return RecognitionSource(scene_name, recogniser, camera_pose,
                                 # no shadows: half the cost, and recognition does not need them
                                 lambda pose: render(scene.world.client, pose.position, pose.rotation, intrinsics,
                                                     shadow=False, hidden=housing),
                                 lambda: Pose.of(*body.link_pose(body.model.root)), operating_range=refine_within)
    return make


#: the variable a source publishes (``<object>/<variable>``) -> how it is made
SOURCES: dict[str, Callable] = {"detected": recognition_source, "clear_views": dough_vision_source}
