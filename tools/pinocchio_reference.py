#!/usr/bin/env python3
"""Reference values from Pinocchio (an independent rigid-body library) for the shipped URDFs.

Writes tests/data/<model>_pinocchio.json: for seeded random states, M(q), h(q, q̇) (nonLinearEffects),
G(q), the swing-foot position and its Jacobian (x, z rows), the centre of mass and both energies.
The Rust test suite compares its own numbers against these. Re-run after changing a URDF:

    pip install pin==4.1.0 numpy && python3 tools/pinocchio_reference.py
"""
import json
import pathlib

import numpy as np
import pinocchio as pin

ROOT = pathlib.Path(__file__).resolve().parent.parent


def reference(urdf: str, out: str, n_states: int, seed: int) -> None:
    model = pin.buildModelFromUrdf(str(ROOT / "models" / urdf))
    model.gravity.linear = np.array([0.0, 0.0, -9.81])
    data = model.createData()
    foot = model.getFrameId("swing_foot")
    rng = np.random.default_rng(seed)
    states = []
    for _ in range(n_states):
        q = rng.uniform(-1.2, 1.2, model.nq)
        qd = rng.uniform(-3.0, 3.0, model.nv)
        M = pin.crba(model, data, q)
        M = np.triu(M) + np.triu(M, 1).T
        h = pin.nonLinearEffects(model, data, q, qd)
        g = pin.computeGeneralizedGravity(model, data, q)
        pin.forwardKinematics(model, data, q, qd)
        pin.updateFramePlacements(model, data)
        p = data.oMf[foot].translation
        J = pin.computeFrameJacobian(model, data, q, foot, pin.LOCAL_WORLD_ALIGNED)[:3]
        com = pin.centerOfMass(model, data, q)
        ke = pin.computeKineticEnergy(model, data, q, qd)
        pe = pin.computePotentialEnergy(model, data, q)
        states.append(
            {
                "q": q.tolist(),
                "qd": qd.tolist(),
                "M": M.tolist(),
                "h": h.tolist(),
                "G": g.tolist(),
                "swing_foot": [p[0], p[2]],
                "J": [J[0].tolist(), J[2].tolist()],
                "com": [com[0], com[2]],
                "kinetic_energy": ke,
                "potential_energy": pe,
            }
        )
    doc = {
        "generator": f"pinocchio {pin.__version__}, tools/pinocchio_reference.py",
        "joints": [model.names[i] for i in range(1, model.njoints)],
        "states": states,
    }
    (ROOT / "tests" / "data" / out).write_text(json.dumps(doc, indent=1) + "\n")
    print(f"wrote tests/data/{out}: {n_states} states, joints {doc['joints']}")


if __name__ == "__main__":
    reference("rabbit.urdf", "rabbit_pinocchio.json", 50, 1)
    reference("three_link.urdf", "three_link_pinocchio.json", 30, 2)
