"""Print reference numbers from Peter Corke's Robotics Toolbox ``Puma560`` as JSON.

Run once, in a throw-away virtual environment that has ``roboticstoolbox-python``
(it is never a dependency of telemanip)::

    python -m venv /tmp/rtb && /tmp/rtb/bin/pip install roboticstoolbox-python
    /tmp/rtb/bin/python tools/make_corke_reference.py > tests/data/corke_puma560_reference.json

The tests compare telemanip's bare arm against these numbers (and against an
independent numpy recursive Newton-Euler of their own).
"""

import json

import numpy as np
import roboticstoolbox as rtb


def main() -> None:
    puma = rtb.models.DH.Puma560()
    rng = np.random.default_rng(20261213)
    cases = []
    named = {"qz": puma.qz, "qr": puma.qr, "qs": puma.qs, "qn": puma.qn}
    for name, q in named.items():
        for k in range(2):
            v = rng.uniform(-1.0, 1.0, 6) if k else np.zeros(6)
            a = rng.uniform(-2.0, 2.0, 6) if k else np.zeros(6)
            cases.append((f"{name}/{k}", np.asarray(q, float), v, a))
    for k in range(4):
        lo, hi = puma.qlim
        q = rng.uniform(lo, hi)
        cases.append((f"random/{k}", q, rng.uniform(-1.0, 1.0, 6), rng.uniform(-2.0, 2.0, 6)))
    out = []
    for label, q, v, a in cases:
        out.append(
            {
                "label": label,
                "q": q.tolist(),
                "v": v.tolist(),
                "a": a.tolist(),
                "inertia": puma.inertia(q).tolist(),
                "gravity": puma.gravload(q).tolist(),
                "rne": puma.rne(q, v, a).tolist(),
                "fkine": puma.fkine(q).A.tolist(),
            }
        )
    print(json.dumps({"source": f"roboticstoolbox-python {rtb.__version__} Puma560", "cases": out}, indent=1))


if __name__ == "__main__":
    main()
