"""Tabulated source data of the paper's robots, as plain numbers (independent of any MJCF).

Serial chains of revolute joints. Each :class:`Link` gives the fixed transform from its parent's frame to its
own frame at q = 0 (``pos`` in m, ``rot`` a 3x3 rotation), the joint axis in its own frame (through its
origin), and the body: mass (kg), centre of mass (m) and inertia about the CoM (kg m^2), both in the link
frame. ``armature`` is the reflected rotor inertia J_m i^2 (kg m^2) and ``lc`` the torque per unit control
(N m/V or N m/A). The MJCF files in ``mjcf/`` are written from these tables (:mod:`jaxocp.robots.mjcf_writer`)
and the tests check MJX against an independent rigid-body implementation of the same tables.

Sources: the Modelica Standard Library's ``MultiBody.Examples.Systems.RobotR3``, Otter's r3 model
(ModelicaAdditions 1.5, ``MultiBody/Examples/Robots/r3.mo``), Otter's R3M2SI (DFVLR model 2 of the Manutec r3,
1988) and the paper's Tables 3, A2, A3, A4 (Xiong, Ding & Chen 2022).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


def rot_x(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[1.0, 0, 0], [0, c, -s], [0, s, c]])


def rot_z(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])


@dataclass(frozen=True)
class Link:
    name: str
    pos: tuple
    axis: tuple
    mass: float
    com: tuple
    inertia: tuple  # (I11, I22, I33, I12, I13, I23) about the CoM, link frame
    armature: float = 0.0
    rot: np.ndarray = field(default_factory=lambda: np.eye(3))

    def inertia_matrix(self) -> np.ndarray:
        i11, i22, i33, i12, i13, i23 = self.inertia
        return np.array([[i11, i12, i13], [i12, i22, i23], [i13, i23, i33]], dtype=np.float64)


@dataclass(frozen=True)
class RobotTable:
    name: str
    links: tuple[Link, ...]
    gravity: tuple
    lc: tuple  # torque per unit control, N m / V or N m / A
    u_max: tuple
    q_max: tuple
    qd_max: tuple
    payload_link: int  # index of the link carrying the payload
    payload_pos: tuple  # m, in that link's frame
    notes: tuple[str, ...] = ()
    control_unit: str = "V"
    rotor_coupling: tuple = ()  # (i, j, value): constant mass-matrix additions M_ij = M_ji += value (kg m^2)


# ---- Manutec r3, six axes (R3M1): drives of MSL FullRobot, bounds of the paper's Table A2 -------------------
R3M1_LC = (-126.0, 252.0, 72.0, -24.8, 21.4, -8.6)
R3M1_ARMATURE = (14.3325, 57.33, 4.68, 1.56816, 1.1290752, 0.421443)  # J_m i^2 for i = (-105, 210, 60, -99, 79.2, -99)
R3M1_LIMITS = dict(
    lc=R3M1_LC,
    u_max=(7.5,) * 6,
    q_max=(2.97, 2.01, 2.86, 3.63, 2.27, 3.15),
    qd_max=(3.0, 1.5, 5.2, 3.4, 4.3, 3.7),
    gravity=(0.0, -9.81, 0.0),
)
_B1 = dict(mass=1.0, com=(0, 0, 0), inertia=(0.58, 1.16, 0.58, 0, 0, 0))  # only I22 = 1.16 acts (see notes)
_B2 = dict(mass=56.5, com=(0.172, 0.205, 0), inertia=(2.58, 0.64, 2.73, -0.46, 0, 0))
_B3 = dict(mass=26.4, com=(0.064, -0.034, 0), inertia=(0.279, 0.245, 0.413, -0.070, 0, 0))
_B6 = dict(mass=0.5, com=(0.05, 0.05, 0.05), inertia=(0.001, 0.001, 0.001, 0, 0, 0))
_Y, _X = (0.0, 1.0, 0.0), (1.0, 0.0, 0.0)

R3M1_MSL = RobotTable(
    name="manutec_r3m1_msl",
    links=(
        Link("b1", (0, 0.351, 0), _Y, armature=R3M1_ARMATURE[0], **_B1),
        Link("b2", (0, 0.324, 0.3), _X, armature=R3M1_ARMATURE[1], **_B2),
        Link("b3", (0, 0.65, 0), _X, armature=R3M1_ARMATURE[2], **_B3),
        Link(
            "b4",
            (0, 0.414, -0.155),
            _Y,
            mass=28.7,
            com=(0, 0, 0),
            inertia=(1.67, 0.081, 1.67, 0, 0, 0),
            armature=R3M1_ARMATURE[3],
        ),
        Link(
            "b5",
            (0, 0.186, 0),
            _X,
            mass=5.2,
            com=(0, 0, 0),
            inertia=(1.25, 0.81, 1.53, 0, 0, 0),
            armature=R3M1_ARMATURE[4],
        ),
        Link("b6", (0, 0.125, 0), _Y, armature=R3M1_ARMATURE[5], **_B6),
    ),
    payload_link=5,
    payload_pos=(0, 0.25, 0),
    notes=(
        "Geometry A: Modelica Standard Library RobotR3 MechanicalStructure (arm lengths matched to KUKA KR15 CAD).",
        "y up, gravity (0, -9.81, 0); joints about y, x, x, y, x, y; the zero pose points straight up.",
        "b1: MSL's I11 = I33 = 0.001 violate the triangle inequality; 0.58 is used (only I22 acts on a pure y "
        "rotation with the CoM on the axis, so the dynamics are unchanged).",
        "Rotor inertias enter as diagonal armature J_m i^2 (MSL's 1-D drive trains have no carrier coupling).",
    ),
    **R3M1_LIMITS,
)

R3M1_R3 = RobotTable(
    name="manutec_r3m1_r3",
    links=(
        Link("b1", (0, 0, 0), _Y, armature=R3M1_ARMATURE[0], **_B1),
        Link("b2", (0, 0, 0), _X, armature=R3M1_ARMATURE[1], **_B2),
        Link("b3", (0, 0.5, 0), _X, armature=R3M1_ARMATURE[2], **_B3),
        Link(
            "b4",
            (0, 0, 0),
            _Y,
            mass=28.7,
            com=(0, 0.32, 0),
            inertia=(1.67, 0.081, 1.67, 0, 0, 0),
            armature=R3M1_ARMATURE[3],
        ),
        Link(
            "b5",
            (0, 0.73, 0),
            _X,
            mass=5.2,
            com=(0, 0.023, 0),
            inertia=(1.25, 0.81, 1.53, 0, 0, 0),
            armature=R3M1_ARMATURE[4],
        ),
        Link("b6", (0, 0, 0), _Y, armature=R3M1_ARMATURE[5], **_B6),
    ),
    payload_link=5,
    payload_pos=(0, 0.25, 0),
    notes=(
        "Geometry B: the original r3 geometry of Otter's Modelica model (ModelicaAdditions r3.mo): joints 1 and 2 "
        "at the origin, arm 2 0.5 m, joint 4 at joint 3, wrist centre 0.73 m along arm 3, flange 0.25 m beyond.",
        "b3 + b4 + b5 lumped with joints 4-6 at zero give R3M2's arm-3 mass 60.3 kg and CoM (0.028, 0.202) m.",
        "b6 (0.5 kg) as in MSL; b1's I11 = I33 set to 0.58 as in geometry A.",
        "Rotor inertias enter as diagonal armature J_m i^2.",
    ),
    **R3M1_LIMITS,
)


# ---- ROCR6 (paper Tables 3, A3, A4) ---------------------------------------------------------------------------
# Table 3 as printed (per link: a, D, alpha, theta offset) makes joints 2 and 3 coaxial; we read it with the
# a and D columns swapped, which gives a UR-type arm (see notes). Entries: (a_{i-1}, d_i, alpha_{i-1}, theta_i).
ROCR6_MDH = (
    (0.0, 0.1223, 0.0, 0.0),
    (0.0, 0.0, np.pi / 2, -np.pi / 2),
    (-0.270, 0.0, 0.0, 0.0),
    (-0.253, 0.1233, 0.0, -np.pi / 2),
    (0.0, 0.1071, np.pi / 2, 0.0),
    (0.0, 0.0991, -np.pi / 2, 0.0),
)
ROCR6_MASS = (1.6895, 3.3798, 1.4040, 0.7111, 0.7111, 0.1043)
ROCR6_COM = (
    (0.0001, -0.0005, -0.0132),
    (-0.2324, 0.0000, -0.2331),
    (-0.1710, 0.0001, 0.0226),
    (0.0001, -0.0142, -0.0081),
    (0.0001, -0.0241, -0.0081),
    (-0.0003, 0.0046, -0.0535),
)
# As printed in Table A3: I11 I12 I13 I22 I23 I33 (kg m^2, about the CoM, MDH frame). Not physically consistent.
ROCR6_INERTIA_PRINTED = (
    (0.0053, 0.0000, 0.0000, 0.0051, 0.0000, 0.0018),
    (-0.1045, 0.0001, 0.1125, -0.1732, 0.0000, -0.0544),
    (0.0028, 0.0000, -0.0209, 0.0803, 0.0000, 0.0584),
    (0.0033, 0.0000, 0.0000, 0.0002, 0.0001, 0.0013),
    (0.0011, 0.0000, 0.0000, 0.0022, 0.0002, 0.0011),
    (-0.0002, 0.0000, -0.0002, 0.0000, 0.0000, 0.0003),
)
INERTIA_FLOOR = 1e-6  # kg m^2: smallest principal moment allowed by the consistency policy


def printed_to_matrix(row) -> np.ndarray:
    i11, i12, i13, i22, i23, i33 = row
    return np.array([[i11, i12, i13], [i12, i22, i23], [i13, i23, i33]], dtype=np.float64)


def nearest_consistent_inertia(inertia: np.ndarray, floor: float = INERTIA_FLOOR) -> np.ndarray:
    """Nearest physically consistent inertia tensor in the same principal axes.

    Principal moments are raised to ``floor`` and then projected (Euclidean) onto the triangle inequalities
    I_i <= I_j + I_k; the principal axes are kept. A consistent tensor is returned unchanged.
    """
    inertia = 0.5 * (inertia + inertia.T)
    vals, vecs = np.linalg.eigh(inertia)
    vals = np.maximum(vals, floor)
    for _ in range(10):
        k = int(np.argmax(vals))
        excess = vals[k] - (vals.sum() - vals[k])
        if excess <= 0:
            break
        shift = (excess + floor) / 3.0  # project onto I_k <= I_i + I_j (with a floor-sized margin)
        vals = vals + shift
        vals[k] -= 2.0 * shift
        vals = np.maximum(vals, floor)
    out = vecs @ np.diag(vals) @ vecs.T
    return 0.5 * (out + out.T)


def _rocr6() -> RobotTable:
    links, changes = [], []
    for i, (a, d, alpha, theta) in enumerate(ROCR6_MDH):
        rot = rot_x(alpha) @ rot_z(theta)
        pos = (a, -np.sin(alpha) * d, np.cos(alpha) * d)
        printed = printed_to_matrix(ROCR6_INERTIA_PRINTED[i])
        fixed = nearest_consistent_inertia(printed)
        if not np.allclose(fixed, printed, atol=1e-12):
            changes.append(
                f"link {i + 1}: principal moments {np.round(np.linalg.eigvalsh(printed), 5).tolist()} -> "
                f"{np.round(np.linalg.eigvalsh(fixed), 6).tolist()}"
            )
        inertia = (fixed[0, 0], fixed[1, 1], fixed[2, 2], fixed[0, 1], fixed[0, 2], fixed[1, 2])
        links.append(
            Link(
                f"link{i + 1}",
                tuple(float(v) for v in np.round(pos, 12)),
                (0.0, 0.0, 1.0),
                mass=ROCR6_MASS[i],
                com=ROCR6_COM[i],
                inertia=tuple(float(v) for v in inertia),
                rot=rot,
            )
        )
    return RobotTable(
        name="rocr6",
        links=tuple(links),
        gravity=(0.0, 0.0, -9.81),
        lc=(101.0,) * 6,
        u_max=(0.21,) * 6,
        q_max=(2.67,) * 6,
        qd_max=(1.74,) * 6,
        payload_link=5,
        payload_pos=(0.0, 0.0, 0.0),
        control_unit="A",
        notes=(
            "Modified DH (Craig): frame i = frame i-1 * Rx(alpha_{i-1}) Tx(a_{i-1}) Rz(theta_i) Tz(d_i); joints "
            "about each frame's z axis; gravity -9.81 along the base z.",
            "Table 3 read with its 'link length a' and 'link offset D' columns swapped: as printed, joints 2 and 3 "
            "are coaxial; swapped, it is a UR-type arm (d1 = 0.1223, a2 = -0.270, a3 = -0.253, d4 = 0.1233, "
            "d5 = 0.1071, d6 = 0.0991 m). The problem is velocity-limited, so t_f does not depend on the reading.",
            "Table A3 as printed is not physically consistent (negative principal moments, triangle inequality); "
            f"each tensor is replaced by the nearest consistent one (floor {INERTIA_FLOOR} kg m^2, same principal "
            "axes): " + "; ".join(changes),
            "No rotor inertia is given for the ROCR6 drives; none is modelled. Payload body at the flange (link 6).",
        ),
    )


ROCR6 = _rocr6()
TABLES = {t.name: t for t in (R3M1_MSL, R3M1_R3, ROCR6)}  # the MJCF files written by mjcf_writer

# ---- Manutec r3, three axes (R3M2 = R3M2SI; the MJCF is hand-written with a rotor-coupling tendon) ----------
_Z = (0.0, 0.0, 1.0)
R3M2 = RobotTable(
    name="manutec_r3m2",
    links=(
        Link("arm1", (0, 0, 0), _Z, mass=1.0, com=(0, 0, 0), inertia=(0.6, 0.6, 1.16, 0, 0, 0), armature=14.3325),
        Link(
            "arm2",
            (0, 0, 0),
            _X,
            mass=56.5,
            com=(0.172, 0, 0.205),
            inertia=(2.58, 2.73, 0.64, 0, -0.46, 0),
            armature=57.33,
        ),
        Link(
            "arm3",
            (0, 0, 0.5),
            _X,
            mass=60.3,
            com=(0.028, 0, 0.202),
            inertia=(5.41, 5.60, 0.39, 0, 0.33, 0),
            armature=4.68,
        ),
    ),
    gravity=(0.0, 0.0, -9.81),
    lc=(-126.0, 252.0, 72.0),
    u_max=(7.5,) * 3,
    q_max=(2.97, 2.01, 2.86),
    qd_max=(3.0, 1.5, 5.2),
    payload_link=2,
    payload_pos=(0.0, 0.0, 0.98),
    rotor_coupling=((1, 2, 0.078),),  # rotor 3 is carried by arm 2: Im r3 on M23
    notes=("R3M2SI (DFVLR model 2): wrist locked, rotor inertia Im = 1.3e-3 kg m^2, gears (-105, 210, 60).",),
)
ALL_TABLES = {**TABLES, R3M2.name: R3M2}  # every robot with tabulated data (FMU builder, reference tests)
