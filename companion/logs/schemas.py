"""JSON schemas of the MCAP channels (``jsonschema`` schema encoding, ``json`` messages).

Where one of Foxglove's well-known schemas fits, the channel carries it under Foxglove's
name (``foxglove.SceneUpdate``, ``foxglove.Log``, ``foxglove.FrameTransform``,
``foxglove.PoseInFrame``) with the field names of Foxglove's schema (the subset written
here), so that Foxglove's 3-D and Log panels show it; the companion's own quantities have
``homing.*`` schemas, whose messages carry no timestamp field: their time is the MCAP
record's log time (UNIX ns). Vectors are ``{x, y, z}`` (NED unless the field says otherwise; a
planar mission has ``z`` 0); times are ``{sec, nsec}`` since the UNIX epoch.
"""

from __future__ import annotations

import json
from typing import Any

NUM = {"type": "number"}
NUM_OR_NULL = {"type": ["number", "null"]}
BOOL = {"type": "boolean"}
BOOL_OR_NULL = {"type": ["boolean", "null"]}
STR = {"type": "string"}
STR_OR_NULL = {"type": ["string", "null"]}
TIME = {"type": "object", "title": "time",
        "properties": {"sec": {"type": "integer", "minimum": 0},
                       "nsec": {"type": "integer", "minimum": 0, "maximum": 999_999_999}}}
VECTOR3 = {"type": "object", "title": "foxglove.Vector3",
           "properties": {"x": NUM, "y": NUM, "z": NUM}}
VECTOR3_OR_NULL = {"oneOf": [VECTOR3, {"type": "null"}]}
QUATERNION = {"type": "object", "title": "foxglove.Quaternion",
              "properties": {"x": NUM, "y": NUM, "z": NUM, "w": NUM}}
POSE = {"type": "object", "title": "foxglove.Pose",
        "properties": {"position": VECTOR3, "orientation": QUATERNION}}
COLOR = {"type": "object", "title": "foxglove.Color",
         "properties": {"r": NUM, "g": NUM, "b": NUM, "a": NUM}}


def _array(items: dict[str, Any]) -> dict[str, Any]:
    return {"type": "array", "items": items}


def _object(title: str, description: str, properties: dict[str, Any]) -> dict[str, Any]:
    return {"title": title, "description": description + " (at the message's log time)",
            "type": "object", "properties": properties}


LINE = {"type": "object", "title": "foxglove.LinePrimitive", "properties": {
    "type": {"type": "integer", "description": "0 LINE_STRIP, 1 LINE_LOOP, 2 LINE_LIST"},
    "pose": POSE, "thickness": NUM, "scale_invariant": BOOL,
    "points": _array({"type": "object", "title": "foxglove.Point3",
                      "properties": {"x": NUM, "y": NUM, "z": NUM}}),
    "color": COLOR, "colors": _array(COLOR), "indices": _array({"type": "integer"})}}
CYLINDER = {"type": "object", "title": "foxglove.CylinderPrimitive", "properties": {
    "pose": POSE, "size": VECTOR3, "bottom_scale": NUM, "top_scale": NUM, "color": COLOR}}
SPHERE = {"type": "object", "title": "foxglove.SpherePrimitive",
          "properties": {"pose": POSE, "size": VECTOR3, "color": COLOR}}
TEXT = {"type": "object", "title": "foxglove.TextPrimitive", "properties": {
    "pose": POSE, "billboard": BOOL, "font_size": NUM, "scale_invariant": BOOL,
    "color": COLOR, "text": STR}}
ENTITY = {"type": "object", "title": "foxglove.SceneEntity", "properties": {
    "timestamp": TIME, "frame_id": STR, "id": STR, "lifetime": TIME, "frame_locked": BOOL,
    "metadata": _array({"type": "object", "title": "foxglove.KeyValuePair",
                        "properties": {"key": STR, "value": STR}}),
    "arrows": _array({"type": "object"}), "cubes": _array({"type": "object"}),
    "spheres": _array(SPHERE), "cylinders": _array(CYLINDER), "lines": _array(LINE),
    "triangles": _array({"type": "object"}), "texts": _array(TEXT),
    "models": _array({"type": "object"})}}

SCHEMAS: dict[str, dict[str, Any]] = {
    "foxglove.SceneUpdate": {
        "title": "foxglove.SceneUpdate", "type": "object",
        "description": "An update to the entities displayed in a 3D scene",
        "properties": {"deletions": _array({"type": "object", "title": "foxglove.SceneEntityDeletion",
                                            "properties": {"timestamp": TIME,
                                                           "type": {"type": "integer"},
                                                           "id": STR}}),
                       "entities": _array(ENTITY)}},
    "foxglove.Log": {
        "title": "foxglove.Log", "type": "object", "description": "A log message",
        "properties": {"timestamp": TIME,
                       "level": {"type": "integer",
                                 "description": "1 DEBUG, 2 INFO, 3 WARNING, 4 ERROR, 5 FATAL"},
                       "message": STR, "name": STR, "file": STR, "line": {"type": "integer"}}},
    "foxglove.FrameTransform": {
        "title": "foxglove.FrameTransform", "type": "object",
        "description": "A transform between two reference frames in 3D space",
        "properties": {"timestamp": TIME, "parent_frame_id": STR, "child_frame_id": STR,
                       "translation": VECTOR3, "rotation": QUATERNION}},
    "foxglove.PoseInFrame": {
        "title": "foxglove.PoseInFrame", "type": "object",
        "description": "A timestamped pose for an object or reference frame in 3D space",
        "properties": {"timestamp": TIME, "frame_id": STR, "pose": POSE}},
    "homing.State": _object("homing.State", "The supervisor's state and action this tick", {
        "state": STR, "action": STR, "visible": _array(STR),
        "frame": {**BOOL, "description": "a new camera frame triggered the tick"},
        "loop_ms": {**NUM, "description": "time the tick took, ms"}}),
    "homing.Transition": _object("homing.Transition", "A change of the supervisor's state", {
        "from": STR, "to": STR, "reason": STR}),
    "homing.Bearings": _object("homing.Bearings", "Unit bearings to the landmarks, NED", {
        "ids": _array(STR), "bearings": _array(VECTOR3),
        "sigma": {**_array(NUM_OR_NULL),
                  "description": "measured: the camera's claimed 1-sigma (rad); tracked: the "
                                 "1-sigma of each bearing rate (1/s); home: absent"}}),
    "homing.Field": _object("homing.Field", "The navigation field's terms (the paper's)", {
        "v_dot_v_star": NUM_OR_NULL, "delta_min": NUM_OR_NULL, "delta_range": NUM_OR_NULL,
        "g_t": NUM_OR_NULL, "s": NUM_OR_NULL, "f": VECTOR3_OR_NULL,
        "angle_to_home_deg": NUM_OR_NULL,
        "fov_margin_deg": {**NUM_OR_NULL,
                           "description": "FOV minus the widest pairwise angle seen, deg"}}),
    "homing.Accel": _object("homing.Accel", "Accelerations, NED, m/s^2", {
        "nominal": {**VECTOR3_OR_NULL, "description": "the law's command"},
        "filtered": {**VECTOR3_OR_NULL, "description": "after the safety filter"},
        "setpoint": {**VECTOR3_OR_NULL, "description": "what was sent (null: nothing)"},
        "velocity_setpoint": {**VECTOR3_OR_NULL,
                              "description": "velocity setpoints only: the velocity sent, m/s"}}),
    "homing.Safety": _object("homing.Safety", "The FOV safety filter's step", {
        "active": BOOL, "infeasible": BOOL, "correction_m_s2": NUM,
        "barrier_deg": NUM_OR_NULL, "margin_deg": NUM_OR_NULL, "worst": STR_OR_NULL}),
    "homing.Velocity": _object("homing.Velocity", "The autopilot's reported velocity, NED, m/s", {
        "velocity": VECTOR3, "speed": NUM}),
    "homing.Gimbal": _object("homing.Gimbal", "A gimbal command sent", {
        "pitch_deg": NUM, "yaw_deg": NUM}),
    "homing.Arrival": _object("homing.Arrival", "The bearing-only arrival test", {
        "condition": {**BOOL, "description": "this instant passes the test (not yet held); the "
                      "angle to home is in homing.Field, the reported speed in homing.Velocity"},
        "max_abs_delta": NUM_OR_NULL,
        "window_s": {**NUM, "description": "how long the held window spans, s"},
        "velocity": {**VECTOR3_OR_NULL,
                     "description": "the velocity the test was given, m/s (the inertial "
                                    "filter's, the report or the corrected report); null: not "
                                    "fed (not HOMING)"},
        "speed": {**NUM_OR_NULL, "description": "its norm, m/s"},
        "tick_speed": {**NUM_OR_NULL,
                       "description": "the every-tick clause's speed, m/s (the inertial "
                                      "filter's plus arrival.speed_sigmas of its 1-sigma); "
                                      "null: none given (no inertial filter) or infinite "
                                      "(fallback true)"},
        "fallback": {**BOOL_OR_NULL,
                     "description": "the inertial filter fell back on the report: the "
                                    "every-tick speed is infinite, no window passes; null: "
                                    "not recorded (an older log)"},
        "velocity_sigma": {**NUM_OR_NULL,
                           "description": "the inertial filter's velocity 1-sigma, m/s; null "
                                          "where it does not run"}}),
    "homing.Margin": _object("homing.Margin", "The true camera-cone margin (simulator)", {
        "fov_margin_deg": NUM_OR_NULL, "cone_margin_deg": NUM_OR_NULL,
        "distance_m": NUM, "speed_m_s": NUM}),
}


def schema_bytes(name: str) -> bytes:
    """The schema ``name`` as the bytes of an MCAP Schema record."""
    return json.dumps(SCHEMAS[name], separators=(",", ":")).encode()
