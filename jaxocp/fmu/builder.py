"""Build an FMI 2.0 Model Exchange FMU of a robot from its tabulated data (not from the MJCF).

The C code computes forward dynamics on its own: world-frame recursive Newton-Euler for the bias forces
(Coriolis, centrifugal, gravity), the mass matrix column by column from the same recursion (qd = 0, no
gravity, qdd = e_j) plus rotor armature and couplings, and a Cholesky solve. A mistake in an MJCF therefore
shows up in :func:`jaxocp.fmu.crosscheck`.

Variables (value references): q1..qn (states, rad), qd1..qdn (states, rad/s), der(q), der(qd) (= qdd,
rad/s^2), u1..un (inputs, V or A), load_kg (parameter, kg). The source FMU is compiled with
``fmpy.build.build_platform_binary`` (CMake + the C compiler).
"""

from __future__ import annotations

import tempfile
import uuid
import zipfile
from dataclasses import replace
from pathlib import Path

from jaxocp.robots.tables import RobotTable

import numpy as np

_C_TEMPLATE = Path(__file__).with_name("robot_fmu.c.in")  # C source with @KEY@ placeholders


def _c_array(values, fmt="{:.17g}") -> str:
    return ", ".join(fmt.format(float(v)) for v in np.ravel(values))


_BASE_UNITS = {
    "V": '<BaseUnit kg="1" m="2" s="-3" A="-1"/>',
    "A": '<BaseUnit A="1"/>',
    "N.m": '<BaseUnit kg="1" m="2" s="-2"/>',
}


def model_description(
    table: RobotTable, identifier: str, guid: str, names=None, alias_derivatives: bool = False
) -> str:
    """modelDescription.xml text (FMI 2.0, Model Exchange, source code).

    ``names`` (a :class:`jaxocp.fmu.VariableMap`) renames the variables, e.g. in a Modelica tool's style;
    ``alias_derivatives`` declares der(q) as an alias of the velocity state (same value reference), as such
    tools export it. The value references, and so the C code, stay the same.
    """
    from jaxocp.fmu.crosscheck import VariableMap

    names = names or VariableMap()
    n = len(table.links)
    unit = table.control_unit
    rows = []
    for template, label, unit_ in ((names.q, "joint position", "rad"), (names.qd, "joint velocity", "rad/s")):
        for i in range(n):
            rows.append(
                f'    <ScalarVariable name="{template.format(i=i + 1)}" valueReference="{len(rows)}" '
                f'causality="local" variability="continuous" initial="exact" description="{label} {i + 1}">'
                f'<Real start="0" unit="{unit_}"/></ScalarVariable>'
            )
    for kind, template in (("q", names.q), ("qd", names.qd)):
        for i in range(n):
            state = (0 if kind == "q" else n) + i + 1
            vr = n + i if kind == "q" and alias_derivatives else len(rows)
            rows.append(
                f'    <ScalarVariable name="der({template.format(i=i + 1)})" valueReference="{vr}" '
                f'causality="local" variability="continuous"><Real derivative="{state}"/></ScalarVariable>'
            )
    for i in range(n):
        rows.append(
            f'    <ScalarVariable name="{names.u.format(i=i + 1)}" valueReference="{4 * n + i}" causality="input" '
            f'variability="continuous" description="control {i + 1}"><Real start="0" unit="{unit}"/>'
            "</ScalarVariable>"
        )
    if names.load:
        rows.append(
            f'    <ScalarVariable name="{names.load}" valueReference="{5 * n}" causality="parameter" '
            'variability="tunable" initial="exact" description="payload mass"><Real start="0" unit="kg"/>'
            "</ScalarVariable>"
        )
    ders = "\n".join(f'      <Unknown index="{2 * n + k + 1}"/>' for k in range(2 * n))
    return f"""<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="{table.name}" guid="{guid}" generationTool="jaxocp.fmu.builder"
  description="Forward dynamics of {table.name} from tabulated data (recursive Newton-Euler, Cholesky)"
  numberOfEventIndicators="0" variableNamingConvention="structured">
  <ModelExchange modelIdentifier="{identifier}" canGetAndSetFMUstate="false" canSerializeFMUstate="false"
    providesDirectionalDerivative="false">
    <SourceFiles><File name="{identifier}.c"/></SourceFiles>
  </ModelExchange>
  <UnitDefinitions>
    <Unit name="rad"><BaseUnit rad="1"/></Unit>
    <Unit name="rad/s"><BaseUnit rad="1" s="-1"/></Unit>
    <Unit name="kg"><BaseUnit kg="1"/></Unit>
    <Unit name="{unit}">{_BASE_UNITS.get(unit, "")}</Unit>
  </UnitDefinitions>
  <ModelVariables>
{chr(10).join(rows)}
  </ModelVariables>
  <ModelStructure>
    <Derivatives>
{ders}
    </Derivatives>
    <InitialUnknowns>
{ders}
    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
"""


def c_source(table: RobotTable, guid: str) -> str:
    n = len(table.links)
    couple = list(table.rotor_coupling) or [(0, 0, 0.0)]
    subs = {
        "NAME": table.name,
        "NQ": str(n),
        "POS": _c_array([link.pos for link in table.links]),
        "ROT": _c_array([np.asarray(link.rot) for link in table.links]),
        "AXIS": _c_array([np.asarray(link.axis) / np.linalg.norm(link.axis) for link in table.links]),
        "MASS": _c_array([link.mass for link in table.links]),
        "COM": _c_array([link.com for link in table.links]),
        "INERTIA": _c_array([link.inertia_matrix() for link in table.links]),
        "ARMATURE": _c_array([link.armature for link in table.links]),
        "LC": _c_array(table.lc),
        "GRAVITY": _c_array(table.gravity),
        "PAYLOAD_LINK": str(table.payload_link),
        "PAYLOAD_POS": _c_array(table.payload_pos),
        "NCOUPLE": str(len(table.rotor_coupling)),
        "COUPLE_I": ", ".join(str(c[0]) for c in couple),
        "COUPLE_J": ", ".join(str(c[1]) for c in couple),
        "COUPLE_V": _c_array([c[2] for c in couple]),
        "GUID": guid,
    }
    text = _C_TEMPLATE.read_text()
    for key, value in subs.items():
        text = text.replace(f"@{key}@", value)
    return text


def _quietly(fn, *args, **kwargs):
    """Run fn with the process's stdout/stderr (CMake's output) captured; shown only if it fails."""
    import os
    import sys

    sys.stdout.flush()
    sys.stderr.flush()
    with tempfile.TemporaryFile(mode="w+") as log:
        saved = os.dup(1), os.dup(2)
        os.dup2(log.fileno(), 1)
        os.dup2(log.fileno(), 2)
        try:
            return fn(*args, **kwargs)
        except Exception as exc:
            os.dup2(saved[0], 1)
            os.dup2(saved[1], 2)
            log.seek(0)
            raise RuntimeError(f"building the FMU failed: {exc}\n{log.read()[-4000:]}") from None
        finally:
            os.dup2(saved[0], 1)
            os.dup2(saved[1], 2)
            os.close(saved[0])
            os.close(saved[1])


def default_fmu_path(robot_table: RobotTable) -> Path:
    """Where built FMUs are kept ($JAXOCP_FMU_DIR, default ~/.cache/jaxocp/fmu)."""
    import os

    root = Path(os.environ.get("JAXOCP_FMU_DIR", Path.home() / ".cache" / "jaxocp" / "fmu"))
    return root / f"{robot_table.name}.fmu"


def build_fmu(
    table: RobotTable,
    out_path: str | Path,
    mass_scale: dict[int, float] | None = None,
    names=None,
    alias_derivatives: bool = False,
) -> Path:
    """Write ``out_path`` (.fmu) with sources and a compiled binary for this platform.

    ``mass_scale`` ({link index: factor}) builds a deliberately altered variant (for testing the cross-check);
    ``names`` and ``alias_derivatives`` write other variable names (see :func:`model_description`).
    """
    import fmpy
    from fmpy.build import build_platform_binary

    if mass_scale:
        links = list(table.links)
        for i, factor in mass_scale.items():
            links[i] = replace(links[i], mass=links[i].mass * factor)
        table = replace(table, links=tuple(links), name=table.name + "_altered")
    out_path = Path(out_path)
    identifier = table.name.replace("-", "_")
    guid = "{" + str(uuid.uuid5(uuid.NAMESPACE_URL, "jaxocp/" + table.name + repr(table))) + "}"
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp) / "fmu"
        (root / "sources").mkdir(parents=True)
        (root / "modelDescription.xml").write_text(model_description(table, identifier, guid, names, alias_derivatives))
        (root / "sources" / f"{identifier}.c").write_text(c_source(table, guid))
        fmpy.read_model_description(str(root / "modelDescription.xml"), validate=True)
        (Path(tmp) / "build").mkdir()
        _quietly(build_platform_binary, root, build_dir=Path(tmp) / "build")
        out_path.parent.mkdir(parents=True, exist_ok=True)
        with zipfile.ZipFile(out_path, "w", zipfile.ZIP_DEFLATED) as zf:
            for f in sorted(root.rglob("*")):
                if f.is_file():
                    zf.write(f, f.relative_to(root).as_posix())
    return out_path
