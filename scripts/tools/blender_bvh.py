"""Open an m3g_lite BVH in Blender, headless, with Blender's own BVH importer; report or render what it got.

Run by Blender's Python, not the course's (it needs ``bpy``):

    blender -b --factory-startup --python scripts/tools/blender_bvh.py -- positions CLIP.bvh OUT.json [FRAME ...]
    blender -b --factory-startup --python scripts/tools/blender_bvh.py -- still CLIP.bvh OUT.png FRAME

``positions``: the world position of every bone's head at the given frames (0-based; default the first, the
middle and the last), turned back from Blender's Z-up into the file's Y-up, in metres, as JSON
``{"frames": [...], "joints": {name: [[x, y, z] per frame]}}``. tests/test_bvh.py compares them with
``m3g_lite.skeleton.forward_kinematics``.
``still``: one frame rendered with Cycles on the CPU (no GPU, no display): a sphere at each joint, a rod
along each bone, a floor, a soft sun; the PNG shown at the end of notebook 06.
"""
import json
import sys

import bpy
from bpy_extras.io_utils import axis_conversion
from mathutils import Vector

AXES = {"axis_forward": "-Z", "axis_up": "Y"}  # the importer's defaults: a Y-up file stands up in Z-up Blender


def _python311_shim():
    """Debian's Blender 3.4 runs on the system's Python 3.11, where open(..., 'rU') is an error, and its BVH
    importer still opens files that way. The importer's own module gets an ``open`` without the 'U' (a
    no-op since Python 3); the parsing stays Blender's."""
    import builtins

    import io_anim_bvh.import_bvh as importer

    importer.open = lambda file, mode="r", *a, **k: builtins.open(file, mode.replace("U", ""), *a, **k)


def load(path: str):
    bpy.ops.wm.read_factory_settings(use_empty=True)
    bpy.ops.preferences.addon_enable(module="io_anim_bvh")
    _python311_shim()
    bpy.ops.import_anim.bvh(filepath=path, global_scale=1.0, frame_start=1, use_fps_scale=False,
                            update_scene_fps=True, update_scene_duration=True, rotate_mode="NATIVE", **AXES)
    arm = next(o for o in bpy.context.scene.objects if o.type == "ARMATURE")
    return arm


def heads(arm, frame: int) -> dict:
    """{bone: head position in the file's axes} at 0-based ``frame``."""
    bpy.context.scene.frame_set(frame + 1)
    back = axis_conversion(from_forward=AXES["axis_forward"], from_up=AXES["axis_up"]).to_4x4().inverted()
    return {pb.name: list(back @ (arm.matrix_world @ pb.head)) for pb in arm.pose.bones}


def positions(path: str, out: str, frames: list[int]) -> None:
    arm = load(path)
    first, last = arm.animation_data.action.frame_range  # the keys the importer wrote: frames 1..T
    n = int(round(last - first)) + 1
    frames = frames or [0, n // 2, n - 1]
    per = [heads(arm, f) for f in frames]
    with open(out, "w") as f:
        json.dump({"frames": frames, "n_frames": n, "fps": bpy.context.scene.render.fps,
                   "joints": {name: [p[name] for p in per] for name in per[0]}}, f)


def still(path: str, out: str, frame: int) -> None:
    arm = load(path)
    bpy.context.scene.frame_set(frame + 1)
    scene = bpy.context.scene
    grey = bpy.data.materials.new("body")
    grey.diffuse_color = (0.15, 0.35, 0.75, 1.0)
    grey.use_nodes = True
    grey.node_tree.nodes["Principled BSDF"].inputs["Base Color"].default_value = (0.15, 0.35, 0.75, 1.0)
    joints = {pb.name: arm.matrix_world @ pb.head for pb in arm.pose.bones}
    for pb in arm.pose.bones:
        head = joints[pb.name]
        radius = 0.012 if ("index" in pb.name or "middle" in pb.name or "ring" in pb.name or "pinky" in pb.name
                           or "thumb" in pb.name) else 0.025
        bpy.ops.mesh.primitive_uv_sphere_add(radius=radius, location=head, segments=12, ring_count=8)
        bpy.context.object.data.materials.append(grey)
        if pb.parent is not None:
            a, b = joints[pb.parent.name], head
            d = b - a
            if d.length > 1e-4:
                bpy.ops.mesh.primitive_cylinder_add(radius=radius * 0.6, depth=d.length, location=(a + b) / 2,
                                                    vertices=8)
                bpy.context.object.rotation_mode = "QUATERNION"
                bpy.context.object.rotation_quaternion = Vector((0, 0, 1)).rotation_difference(d)
                bpy.context.object.data.materials.append(grey)
    arm.hide_render = True
    lowest = min(p.z for p in joints.values())
    bpy.ops.mesh.primitive_plane_add(size=6, location=(0, 0, lowest - 0.02))
    floor = bpy.data.materials.new("floor")
    floor.use_nodes = True
    floor.node_tree.nodes["Principled BSDF"].inputs["Base Color"].default_value = (0.85, 0.85, 0.82, 1.0)
    bpy.context.object.data.materials.append(floor)
    centre = sum(joints.values(), Vector()) / len(joints)
    bpy.ops.object.light_add(type="SUN", location=(2, -3, 4))
    bpy.context.object.data.energy = 3.0
    bpy.context.object.data.angle = 0.5  # a wide sun: soft shadows that read on a projector
    # A three-quarter front view (the body faces Blender's -Y) from a little above, far enough that the
    # body fills about 85 % of the frame's height: vertical field of view 2 atan(18 / 60) at a 60 mm lens.
    height = max(p.z for p in joints.values()) - lowest + 0.1
    centre.z = lowest + height / 2
    distance = height / 0.85 / (2 * 18 / 60)
    view = Vector((0.42, -1.0, 0.18)).normalized()
    bpy.ops.object.camera_add(location=centre + distance * view)
    cam = bpy.context.object
    cam.rotation_euler = (centre - cam.location).to_track_quat("-Z", "Y").to_euler()
    cam.data.lens = 60
    cam.data.sensor_fit = "VERTICAL"
    cam.data.sensor_height = 36.0
    scene.camera = cam
    scene.world = bpy.data.worlds.new("sky")
    scene.world.color = (0.9, 0.9, 0.9)
    scene.render.engine = "CYCLES"
    scene.cycles.device = "CPU"
    scene.cycles.samples = 32
    scene.cycles.use_denoising = False  # Debian's build has no OpenImageDenoise
    scene.render.resolution_x, scene.render.resolution_y = 360, 400
    scene.render.image_settings.file_format = "PNG"
    scene.render.filepath = out
    bpy.ops.render.render(write_still=True)


if __name__ == "__main__":
    args = sys.argv[sys.argv.index("--") + 1:]
    mode, path, out = args[:3]
    if mode == "positions":
        positions(path, out, [int(a) for a in args[3:]])
    elif mode == "still":
        still(path, out, int(args[3]))
    else:
        sys.exit(f"unknown mode {mode!r}: positions or still")
