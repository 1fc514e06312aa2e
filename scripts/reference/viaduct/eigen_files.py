"""OpenSees's own modal export of the girder on bearings of `bearings_ref.py`, as an
OpenSees user writes it: a `modalProperties -file` report, one `Node` recorder per mode
(`"eigen N"`, the deck nodes, `-dof 1 2 3`) and the deck's node table. Written to
`tests/fixtures/opensees-eigen/` for `src/input/eigen_recorder.rs`'s tests, which read
them as a user's upload and compare the modes with quakedrive's own build of the same spec.

    /tmp/ops/bin/python scripts/reference/viaduct/eigen_files.py tests/fixtures/opensees-eigen

Modes: the first 12 of the default solver (genBandArpack); the report's participation
factors and the recorders' eigenvectors are both OpenSees's mass-normalised ones.
"""

import os
import sys

import openseespy.opensees as ops

sys.path.insert(0, os.path.dirname(__file__))
import bearings_ref as ref  # noqa: E402

MODES = 12


def main(out):
    os.makedirs(out, exist_ok=True)
    xs, deck, _columns, _mass = ref.build()
    for k in range(1, MODES + 1):
        # Half of them with -time, as recorders are often written: the reader takes both.
        time = ["-time"] if k % 2 == 0 else []
        ops.recorder("Node", "-file", os.path.join(out, f"mode{k}.out"), *time, "-node", *deck,
                     "-dof", 1, 2, 3, f"eigen {k}")
    ops.eigen(MODES)
    ops.modalProperties("-file", os.path.join(out, "modal_report.txt"))
    ops.record()
    ops.wipe()
    with open(os.path.join(out, "nodes.csv"), "w") as f:
        f.write("node_id,x_m,y_m,z_m,support\n")
        for tag, x in zip(deck, xs):
            f.write(f"{tag},{x:.1f},0.0,0.0,\n")


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "tests/fixtures/opensees-eigen")
