"""The DART world of a scene: static furniture, hinged doors, placed objects and the robot."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import dartpy as dart
import numpy as np

from services.sim_bridge.dart_robot import DartRobot, load_robot
from world.arrangement import Arrangement, arrangement_solids
from world.geometry import Solid
from world.robot import RobotParams, urdf_path
from world.scene import DoorHinge, Scene, door_hinge, door_pose, scene_solids

DOOR_DAMPING = 2.0  # N m s / rad: a released door stops within a few centimetres instead of coasting on
# (no Coulomb hinge friction: DART's friction constraint with the grasp weld and contacts gave NaN states)
DOOR_LEAF_MASS = 2.0


def isometry(T: np.ndarray) -> dart.math.Isometry3:
    """A DART isometry from a 4x4 matrix."""
    iso = dart.math.Isometry3()
    iso.set_matrix(np.asarray(T, dtype=float))
    return iso


def shape_of(solid: Solid) -> dart.dynamics.Shape:
    """The DART shape of a primitive solid."""
    if solid.kind == "box":
        return dart.dynamics.BoxShape(np.asarray(solid.size, dtype=float))
    if solid.kind == "sphere":
        return dart.dynamics.SphereShape(float(solid.size[0]))
    return dart.dynamics.CylinderShape(float(solid.size[0]), float(solid.size[2]))


def add_shape(body: dart.dynamics.BodyNode, solid: Solid, T_body_solid: np.ndarray) -> None:
    """Attach a collision + visual shape node for a solid to a body at a relative pose."""
    node = body.createShapeNode(shape_of(solid), solid.name)
    node.createVisualAspect().setColor(np.asarray(solid.color, dtype=float))
    node.createCollisionAspect()
    node.createDynamicsAspect()
    node.setRelativeTransform(isometry(T_body_solid))


def static_skeleton(name: str, solids: Sequence[Solid]) -> dart.dynamics.Skeleton:
    """One skeleton whose single body is welded to the world and carries every solid."""
    skel = dart.dynamics.Skeleton(name)
    _, body = skel.createWeldJointAndBodyNodePair()
    body.setName(name)
    for s in solids:
        add_shape(body, s, s.pose)
    skel.setMobile(False)
    return skel


def door_skeleton(hinge: DoorHinge, color: tuple[float, float, float]) -> dart.dynamics.Skeleton:
    """A door as a revolute joint about the hinge axis, limited to 0..max_angle, damped."""
    skel = dart.dynamics.Skeleton(f"door:{hinge.container}")
    props = dart.dynamics.RevoluteJointProperties()
    props.mName = f"{hinge.container}/hinge"
    props.mAxis = np.array([0.0, 0.0, 1.0])
    props.mT_ParentBodyToJoint = isometry(hinge.T_world_hinge)
    joint, body = skel.createRevoluteJointAndBodyNodePair(None, props)
    body.setName(f"{hinge.container}/door")
    joint.setPositionLowerLimit(0, 0.0)
    joint.setPositionUpperLimit(0, hinge.max_angle)
    joint.setLimitEnforcement(True)
    joint.setDampingCoefficient(0, DOOR_DAMPING)
    leaf = Solid(f"{hinge.container}/door", "box", hinge.leaf_size, np.eye(4), color, hinge.label)
    handle = Solid(f"{hinge.container}/handle", "box", hinge.handle_size, np.eye(4), color, hinge.label)
    add_shape(body, leaf, hinge.T_hinge_leaf)
    add_shape(body, handle, hinge.T_hinge_handle)
    w, t, h = hinge.leaf_size
    inertia = dart.dynamics.Inertia(
        DOOR_LEAF_MASS, hinge.T_hinge_leaf[:3, 3],
        DOOR_LEAF_MASS / 12.0 * np.diag([t * t + h * h, w * w + h * h, w * w + t * t]),
    )
    body.setInertia(inertia)
    return skel


@dataclass
class SimWorld:
    """A built world and the handles the bridge needs."""

    scene: Scene
    arrangement: Arrangement | None
    world: dart.simulation.World
    robot: DartRobot
    hinges: dict[str, DoorHinge]
    door_joints: dict[str, dart.dynamics.Joint]
    object_solids: list[Solid] = field(default_factory=list)

    def door_angles(self) -> dict[str, float]:
        """Current angle of every door (rad, 0 closed; the solver's tiny limit overshoots clipped)."""
        return {name: float(np.clip(j.getPosition(0), 0.0, self.hinges[name].max_angle))
                for name, j in self.door_joints.items()}

    def set_door_angle(self, name: str, angle: float) -> None:
        """Teleport a door (resets and tests)."""
        joint = self.door_joints[name]
        joint.setPosition(0, float(np.clip(angle, 0.0, self.hinges[name].max_angle)))
        joint.setVelocity(0, 0.0)

    def solids(self) -> list[Solid]:
        """Every solid the sensors see, doors at their current angles."""
        return scene_solids(self.scene, self.door_angles()) + self.object_solids

    def door_handle_pose(self, name: str) -> np.ndarray:
        """World pose of a door's handle now."""
        return door_pose(self.hinges[name], self.door_angles()[name])[1]


def build_world(
    scene: Scene,
    arrangement: Arrangement | None,
    time_step: float,
    params: RobotParams | None = None,
) -> SimWorld:
    """Build the DART world of a scene and an arrangement, robot at the dock with the Bullet detector."""
    world = dart.simulation.World()
    world.setTimeStep(time_step)
    world.setGravity(np.array([0.0, 0.0, -9.81]))
    world.getConstraintSolver().setCollisionDetector(dart.collision.BulletCollisionDetector())
    hinges = {c.name: door_hinge(c) for c in scene.containers}
    door_parts = {f"{n}/door" for n in hinges} | {f"{n}/handle" for n in hinges}
    objects = arrangement_solids(arrangement) if arrangement is not None else []
    static = [s for s in scene_solids(scene) if s.name not in door_parts] + objects
    static_skel = static_skeleton("scene", static)
    world.addSkeleton(static_skel)
    # A closed door touches its container's panels: those contacts are not physics worth solving.
    # getCollisionOption() returns a copy, so assigning its collisionFilter would be lost: add the pairs
    # to the solver's own (shared) body-node filter instead.
    contacts = world.getConstraintSolver().getCollisionOption().collisionFilter
    door_joints = {}
    colors = {c.name: c.color for c in scene.containers}
    for name, hinge in hinges.items():
        skel = door_skeleton(hinge, colors[name])
        world.addSkeleton(skel)
        door_joints[name] = skel.getJoint(0)
        contacts.addBodyNodePairToBlackList(skel.getBodyNode(0), static_skel.getBodyNode(0))
    robot = load_robot(world, urdf_path(), params)
    robot.skeleton.setSelfCollisionCheck(False)
    robot.set_base_pose(scene.dock.x, scene.dock.y, scene.dock.yaw)
    return SimWorld(scene, arrangement, world, robot, hinges, door_joints, objects)
