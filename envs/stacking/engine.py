"""The Fetch-and-Stack world as a pure engine: a MuJoCo scene written here, stepped at 25 Hz.

A table, N cubes with free joints, and a gripper: a free body welded to a
mocap body (the end effector follows the mocap as in Gymnasium-Robotics'
Fetch) carrying two fingers on slide joints driven by position actuators.
Nothing here knows about Gymnasium; the geometry and physics are the data in
``world.toml``.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from ot_bench.data import load_toml

WORLD_FILE = Path(__file__).with_name("world.toml")
MAX_BLOCKS = 4
_FULL_STATE = mujoco.mjtState.mjSTATE_INTEGRATION  # what a snapshot holds of the simulation: all it steps from
COLOURS = ("0.85 0.2 0.2 1", "0.2 0.6 0.9 1", "0.95 0.75 0.1 1", "0.3 0.75 0.3 1")


@dataclass(frozen=True)
class Spec:
    """``world.toml``, as read."""

    data: dict

    @classmethod
    def load(cls, path: Path = WORLD_FILE) -> Spec:
        return cls(load_toml(path))

    def __getitem__(self, key: str) -> dict:
        return self.data[key]

    def max_steps(self, n_blocks: int) -> int:
        return self.data["episode"]["max_steps"][n_blocks - 1]

    def block_height(self, level: int) -> float:
        """z of a block's centre when it rests at ``level`` of a tower (0: on the table)."""
        half = self.data["blocks"]["half_size"]
        return self.data["table"]["height"] + half + 2 * half * level


def scene_xml(spec: Spec, n_blocks: int) -> str:
    """The MJCF of the scene with ``n_blocks`` cubes."""
    physics, table, blocks, gripper = spec["physics"], spec["table"], spec["blocks"], spec["gripper"]
    half, (tx, ty), (hx, hy) = blocks["half_size"], table["centre"], table["half_size"]
    fx, fy, fz = gripper["finger_half_size"]
    open_ = gripper["finger_open"]
    friction = " ".join(map(str, blocks["friction"]))
    cubes = "\n".join(
        f"""    <body name="block{i}" pos="{tx} {ty} {spec.block_height(i)}">
      <freejoint name="block{i}"/>
      <geom name="block{i}" type="box" size="{half} {half} {half}" mass="{blocks["mass"]}"
            friction="{friction}" rgba="{COLOURS[i]}" condim="3"/>
    </body>"""
        for i in range(n_blocks)
    )
    goals = "\n".join(  # where the tower goes: drawn, never touched
        f"""    <site name="goal{i}" type="box" size="{half} {half} {half}" rgba="{COLOURS[i][:-1]}0.3"/>"""
        for i in range(n_blocks)
    )
    return f"""<mujoco model="ot_bench_stack{n_blocks}">
  <option timestep="{physics["timestep"]}" integrator="{physics["integrator"]}" cone="{physics["cone"]}"
          impratio="{physics["impratio"]}" iterations="{physics["iterations"]}"/>
  <visual><global offwidth="640" offheight="480"/></visual>
  <default><geom solref="{physics["contact_solref"]} 1"/></default>
  <worldbody>
    <light pos="1.3 0.75 2.0" dir="0 0 -1" directional="true"/>
    <geom name="floor" type="plane" size="3 3 0.1" rgba="0.8 0.8 0.8 1"/>
    <geom name="table" type="box" pos="{tx} {ty} {table["height"] / 2}" size="{hx} {hy} {table["height"] / 2}"
          rgba="0.55 0.4 0.3 1" friction="{friction}"/>
    <body name="mocap" mocap="true" pos="{" ".join(map(str, gripper["start"]))}"/>
    <body name="gripper" pos="{" ".join(map(str, gripper["start"]))}" gravcomp="1">
      <freejoint name="gripper"/>
      <geom name="palm" type="box" pos="0 0 {fz + 0.01}" size="0.015 {open_ + 2 * fy} 0.01" mass="0.2"
            rgba="0.3 0.3 0.3 1"/>
      <body name="left_finger" pos="0 0 0" gravcomp="1">
        <joint name="left_finger" type="slide" axis="0 1 0" range="0 {open_}" damping="{gripper["finger_damping"]}"/>
        <geom name="left_finger" type="box" pos="0 {fy} 0" size="{fx} {fy} {fz}" mass="0.02"
              friction="{friction}" condim="4" rgba="0.2 0.2 0.2 1"/>
      </body>
      <body name="right_finger" pos="0 0 0" gravcomp="1">
        <joint name="right_finger" type="slide" axis="0 -1 0" range="0 {open_}" damping="{gripper["finger_damping"]}"/>
        <geom name="right_finger" type="box" pos="0 {-fy} 0" size="{fx} {fy} {fz}" mass="0.02"
              friction="{friction}" condim="4" rgba="0.2 0.2 0.2 1"/>
      </body>
    </body>
{cubes}
{goals}
  </worldbody>
  <equality>
    <weld body1="mocap" body2="gripper" solref="0.02 1"/>
  </equality>
  <contact>
    <exclude body1="gripper" body2="left_finger"/>
    <exclude body1="gripper" body2="right_finger"/>
    <exclude body1="left_finger" body2="right_finger"/>
  </contact>
  <actuator>
    <position name="left_finger" joint="left_finger" kp="{gripper["finger_kp"]}" ctrlrange="0 {open_}"/>
    <position name="right_finger" joint="right_finger" kp="{gripper["finger_kp"]}" ctrlrange="0 {open_}"/>
  </actuator>
</mujoco>
"""


class StackingWorld:
    """One scene: set block poses, move the gripper, step the physics.

    ``step(action)`` takes ``action`` in [-1, 1]^4: the end-effector
    displacement (scaled by ``max_move``, kept inside the workspace) and the
    gripper command (-1 closed, +1 open, linear in between).
    """

    def __init__(self, spec: Spec, n_blocks: int) -> None:
        if not 1 <= n_blocks <= MAX_BLOCKS:
            raise ValueError(f"n_blocks must be 1 to {MAX_BLOCKS}, got {n_blocks!r}")
        self.spec, self.n_blocks = spec, n_blocks
        self.model = mujoco.MjModel.from_xml_string(scene_xml(spec, n_blocks))
        self.data = mujoco.MjData(self.model)
        self.substeps = spec["physics"]["substeps"]
        self.dt = self.model.opt.timestep * self.substeps
        self.low = np.array(spec["workspace"]["low"])
        self.high = np.array(spec["workspace"]["high"])
        self.max_move = spec["gripper"]["max_move"]
        self.finger_open = spec["gripper"]["finger_open"]
        self.steps = 0
        self.gripper_command = 1.0  # the last gripper command: -1 closed, +1 open
        model = self.model
        self._block_qpos = np.array(
            [model.jnt_qposadr[model.joint(f"block{i}").id] for i in range(n_blocks)], dtype=np.intp
        )
        self._block_qvel = np.array(
            [model.jnt_dofadr[model.joint(f"block{i}").id] for i in range(n_blocks)], dtype=np.intp
        )
        self._gripper_body = model.body("gripper").id
        self._block_bodies = np.array([model.body(f"block{i}").id for i in range(n_blocks)])
        self._fingers = np.array(
            [model.jnt_qposadr[model.joint(name).id] for name in ("left_finger", "right_finger")], dtype=np.intp
        )
        self._gripper_qpos = model.jnt_qposadr[model.joint("gripper").id]
        self._gripper_qvel = model.jnt_dofadr[model.joint("gripper").id]
        self._start = np.array(spec["gripper"]["start"])

    def reset(self, block_positions: np.ndarray, goal: np.ndarray) -> None:
        """Blocks at ``block_positions`` (n, 3), upright and still; the gripper open at its start.

        ``goal`` (n, 3) only places the translucent markers of the tower.
        """
        mujoco.mj_resetData(self.model, self.data)
        self.model.site_pos[:] = goal
        qpos = self.data.qpos
        for address, position in zip(self._block_qpos, block_positions, strict=True):
            qpos[address : address + 7] = (*position, 1.0, 0.0, 0.0, 0.0)  # upright: identity quaternion
        qpos[self._gripper_qpos : self._gripper_qpos + 7] = (*self._start, 1.0, 0.0, 0.0, 0.0)
        qpos[self._fingers] = self.finger_open
        self.data.mocap_pos[0] = self._start
        self.data.ctrl[:] = self.finger_open
        self.gripper_command = 1.0
        mujoco.mj_forward(self.model, self.data)
        self.steps = 0

    def snapshot(self) -> dict[str, np.ndarray]:
        """The simulation's integration state (MuJoCo's ``mjSTATE_INTEGRATION``: time, positions, velocities,
        controls, mocap) and the gripper's last command."""
        state = np.zeros(mujoco.mj_stateSize(self.model, _FULL_STATE))
        mujoco.mj_getState(self.model, self.data, state, _FULL_STATE)
        return {"physics": state, "gripper_command": np.array([self.gripper_command])}

    def restore(self, state: dict[str, np.ndarray]) -> None:
        """Start from ``state`` (a :meth:`snapshot` of a world with as many blocks), its step count at 0."""
        physics, size = np.asarray(state["physics"], dtype=np.float64), mujoco.mj_stateSize(self.model, _FULL_STATE)
        if physics.shape != (size,):
            raise ValueError(
                f"not a snapshot of a {self.n_blocks}-block stacking world: its simulation state has "
                f"{physics.shape[0] if physics.ndim == 1 else physics.shape} numbers, this world's {size}"
            )
        mujoco.mj_resetData(self.model, self.data)
        mujoco.mj_setState(self.model, self.data, physics, _FULL_STATE)
        self.gripper_command = float(state["gripper_command"][0])
        mujoco.mj_forward(self.model, self.data)
        self.steps = 0

    def step(self, action: np.ndarray) -> None:
        target = np.clip(self.data.mocap_pos[0] + self.max_move * action[:3], self.low, self.high)
        self.data.mocap_pos[0] = target
        self.gripper_command = float(action[3])
        self.data.ctrl[:] = self.finger_open * (action[3] + 1.0) / 2.0
        mujoco.mj_step(self.model, self.data, nstep=self.substeps)
        self.steps += 1

    @property
    def gripper_position(self) -> np.ndarray:
        return self.data.xpos[self._gripper_body].copy()

    @property
    def gripper_velocity(self) -> np.ndarray:
        return self.data.qvel[self._gripper_qvel : self._gripper_qvel + 3].copy()

    @property
    def fingers(self) -> np.ndarray:
        """Each finger's opening from the centre, in [0, finger_open]."""
        return self.data.qpos[self._fingers].copy()

    def block_position(self, i: int) -> np.ndarray:
        return self.data.xpos[self._block_bodies[i]].copy()

    @property
    def block_positions(self) -> np.ndarray:
        return self.data.xpos[self._block_bodies].copy()

    @property
    def block_quaternions(self) -> np.ndarray:
        return self.data.xquat[self._block_bodies].copy()

    def block_velocities(self) -> np.ndarray:
        """(n, 6): linear then angular velocity of each block."""
        index = self._block_qvel[:, None] + np.arange(6)
        return self.data.qvel[index].copy()
