"""Robot parameters: the project's defaults (docs/model.md), validation, TOML in and out.

The drone's mass and inertia are those of the hector quadrotor shipped by the
``example-robot-data`` package, read from its URDF at run time.
"""

from __future__ import annotations

import dataclasses
import functools
import importlib.metadata
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..config import TomlSettings
from ..errors import ParameterError, ResourceError

#: Path of the hector quadrotor inside example-robot-data's share folder.
HECTOR_URDF = "example-robot-data/robots/hector_description/robots/quadrotor_base.urdf"
#: URDF ``package://`` address of the hector quadrotor's visual mesh.
HECTOR_MESH_URI = (
    "package://example-robot-data/robots/hector_description/meshes/quadrotor/quadrotor_base.dae"
)


@functools.lru_cache(maxsize=1)
def example_robot_data_share() -> Path:
    """The ``share`` folder of the installed ``example-robot-data`` package.

    It holds ``example-robot-data/robots/...`` and is the package path that
    resolves the URDF's ``package://example-robot-data/...`` mesh addresses.

    Raises
    ------
    ResourceError
        If the package is not installed or does not ship the hector quadrotor.
    """
    try:
        files = importlib.metadata.files("example-robot-data") or []
    except importlib.metadata.PackageNotFoundError as exc:
        raise ResourceError(
            "the Python package 'example-robot-data' is not installed; "
            "install it with `pip install example-robot-data`"
        ) from exc
    for entry in files:
        path = str(entry).replace("\\", "/")
        if path.endswith(HECTOR_URDF):
            located = Path(entry.locate()).resolve()
            share = located.parents[HECTOR_URDF.count("/")]
            if located.is_file():
                return share
    raise ResourceError(
        f"example-robot-data is installed but ships no {HECTOR_URDF}; "
        "reinstall it with `pip install --force-reinstall example-robot-data`"
    )


@functools.lru_cache(maxsize=1)
def hector_inertia() -> tuple[float, tuple[tuple[float, float, float], ...]]:
    """Mass (kg) and 3×3 inertia (kg·m², at the CoM) of the hector quadrotor."""
    path = example_robot_data_share() / HECTOR_URDF
    inertial = ET.parse(path).getroot().find("link/inertial")
    if inertial is None:
        raise ResourceError(f"{path} has no <inertial> element")
    mass = float(inertial.find("mass").get("value"))
    i = {k: float(v) for k, v in inertial.find("inertia").attrib.items()}
    inertia = (
        (i["ixx"], i["ixy"], i["ixz"]),
        (i["ixy"], i["iyy"], i["iyz"]),
        (i["ixz"], i["iyz"], i["izz"]),
    )
    return mass, inertia


def _hector_mass() -> float:
    return hector_inertia()[0]


def _hector_inertia() -> tuple[tuple[float, float, float], ...]:
    return hector_inertia()[1]


#: Largest rotor time constant (s) taken: beyond it, a value in milliseconds, most likely.
ROTOR_TIME_CONSTANT_MAX = 0.5


@dataclass(frozen=True)
class RobotParams(TomlSettings):
    """Physical parameters of the flying parallel robot (SI units).

    Defaults are the project's (docs/model.md); the drone's mass and inertia default to
    the hector quadrotor of example-robot-data. All fields are validated on
    construction and a :class:`~flypar.errors.ParameterError` names the first
    bad one. TOML in and out: :meth:`load`, :meth:`save`, :meth:`to_toml`.
    """

    toml_title = "flypar robot parameters (SI units)"

    drone_mass: float = field(default_factory=_hector_mass)
    """m_d, mass of each drone (kg)."""
    drone_inertia: tuple[tuple[float, float, float], ...] = field(default_factory=_hector_inertia)
    """3×3 inertia of each drone about its CoM, in its body frame (kg·m²)."""
    arm_length: float = 0.25
    """L, distance from the drone's centre to each rotor ("+" layout) (m)."""
    yaw_moment_coefficient: float = 0.016
    """c_tau, yaw moment per newton of rotor thrust (m)."""
    rotor_force_min: float = 0.0
    """Lowest force one rotor can give (N)."""
    rotor_force_max: float = 12.0
    """Highest force one rotor can give (N)."""
    rotor_time_constant: float = 0.0
    """T, time constant of each rotor's first-order lag behind its command (s): its force
    follows ``T ḟ = f_cmd − f``. 0 (the default): the paper's rotor, which gives what it
    is asked at once. The plant lags its rotors by its robot's T; the controller and the
    estimator assume their model's (docs/control.md, "Rotors that lag")."""
    joint_offset: float = 0.20
    """d, distance from joint ① (②) to drone 1's (2's) CoM along the drone's y axis (m)."""
    link_length: float = 0.60
    """l, length of each passive link (m)."""
    link_mass: float = 0.25
    """m_l, mass of each passive link (kg), a uniform tube."""
    link_axial_inertia: float = 2.5e-5
    """Inertia of a link about its own axis (kg·m²)."""
    effector_mass: float = 0.50
    """m_e, mass of the tool at joint ③, carried by link B1 (kg)."""
    effector_inertia: float = 1e-4
    """Inertia of the tool about each axis (kg·m²)."""
    gravity: float = 9.81
    """g, gravity along −z (m/s²)."""

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            if f.name == "drone_inertia":
                continue
            value = getattr(self, f.name)
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise ParameterError(f.name, value, "must be a number")
            if not np.isfinite(value):
                raise ParameterError(f.name, value, "must be finite")
            object.__setattr__(self, f.name, float(value))
        for name in (
            "drone_mass",
            "arm_length",
            "yaw_moment_coefficient",
            "joint_offset",
            "link_length",
            "link_mass",
            "link_axial_inertia",
            "effector_mass",
            "effector_inertia",
            "gravity",
        ):
            if getattr(self, name) <= 0.0:
                raise ParameterError(name, getattr(self, name), "must be positive")
        inertia = self.drone_inertia
        try:
            matrix = np.array(inertia, dtype=float)
        except (TypeError, ValueError) as exc:
            raise ParameterError("drone_inertia", inertia, "must be a 3×3 matrix") from exc
        if matrix.shape != (3, 3) or not np.all(np.isfinite(matrix)):
            raise ParameterError("drone_inertia", inertia, "must be a finite 3×3 matrix")
        if not np.allclose(matrix, matrix.T, rtol=0.0, atol=1e-12):
            raise ParameterError("drone_inertia", inertia, "must be symmetric")
        if np.linalg.eigvalsh(matrix).min() <= 0.0:
            raise ParameterError("drone_inertia", inertia, "must be positive definite")
        object.__setattr__(self, "drone_inertia", tuple(tuple(map(float, r)) for r in matrix))
        if self.joint_offset >= self.arm_length:
            raise ParameterError(
                "joint_offset",
                self.joint_offset,
                f"|d| must be smaller than the drone's arm_length ({self.arm_length} m), "
                "or the joint would sit outside the drone",
            )
        if self.rotor_time_constant < 0.0:
            raise ParameterError(
                "rotor_time_constant", self.rotor_time_constant, "must be >= 0 s (0: no lag)"
            )
        if self.rotor_time_constant > ROTOR_TIME_CONSTANT_MAX:
            raise ParameterError(
                "rotor_time_constant",
                self.rotor_time_constant,
                f"a rotor lags tens of milliseconds, at most {ROTOR_TIME_CONSTANT_MAX:g} s "
                "here: give it in seconds (e.g. 0.03 for 30 ms)",
            )
        if self.rotor_force_min < 0.0:
            raise ParameterError("rotor_force_min", self.rotor_force_min, "must be >= 0 N")
        if self.rotor_force_max <= self.rotor_force_min:
            raise ParameterError(
                "rotor_force_max",
                self.rotor_force_max,
                f"must be larger than rotor_force_min ({self.rotor_force_min} N)",
            )

    # -- derived quantities -------------------------------------------------
    @property
    def drone_inertia_matrix(self) -> np.ndarray:
        """Drone inertia as a (3, 3) array (kg·m²)."""
        return np.array(self.drone_inertia)

    @property
    def total_mass(self) -> float:
        """m_t, mass of the whole robot (kg)."""
        return 2.0 * self.drone_mass + 2.0 * self.link_mass + self.effector_mass

    @property
    def offsets(self) -> tuple[float, float]:
        """Signed joint-to-CoM offsets (d_1, d_2) = (+d, −d) of docs/model.md (m)."""
        return self.joint_offset, -self.joint_offset


def resolve_params(params: RobotParams | str | Path | None, name: str = "params") -> RobotParams:
    """``params`` as a :class:`RobotParams`: itself, read from a TOML file path
    (:meth:`RobotParams.load`), or the defaults for ``None``; anything else is refused as
    the parameter ``name``."""
    if params is None:
        return RobotParams()
    if isinstance(params, RobotParams):
        return params
    if isinstance(params, (str, Path)):
        return RobotParams.load(params)
    raise ParameterError(name, params, "must be a RobotParams, a TOML file path or None")
