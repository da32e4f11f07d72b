#!/usr/bin/env python3
"""Print the OpenSim 4.6 numbers of crates/io/tests/wrap_torus.rs (its `OPENSIM` table).

Reads the test's one-pin model with a WrapTorus (the `TORUS_MODEL` string in that file), loads
it in OpenSim 4.6 and, at theta = -0.3, 0.1, 0.5 and 0.9 rad, prints the muscle's length
(GeometryPath.getLength), its moment arm about theta (Muscle.computeMomentArm) and whether the
current path holds PathWrapPoints, as the Rust rows to paste into the test.

Usage:  python3 tools/golden/gen_torus_path_golden.py
"""
import os
import re
import tempfile

import opensim as osim

HERE = os.path.dirname(os.path.abspath(__file__))
TEST = os.path.join(HERE, "..", "..", "crates", "io", "tests", "wrap_torus.rs")


def main():
    text = open(TEST, encoding="utf-8").read()
    xml = re.search(r'const TORUS_MODEL: &str = r#"(.*?)"#;', text, re.S).group(1)
    with tempfile.TemporaryDirectory() as tmp:
        path = os.path.join(tmp, "tiny_torus.osim")
        with open(path, "w", encoding="utf-8") as f:
            f.write(xml)
        model = osim.Model(path)
        state = model.initSystem()
        muscle = model.getMuscles().get("flexor")
        coord = model.getCoordinateSet().get("theta")
        for theta in (-0.3, 0.1, 0.5, 0.9):
            coord.setValue(state, theta)
            model.realizePosition(state)
            geometry = muscle.getGeometryPath()
            length = geometry.getLength(state)
            arm = muscle.computeMomentArm(state, coord)
            current = geometry.getCurrentPath(state)
            wrapped = any(current.get(i).getConcreteClassName() == "PathWrapPoint" for i in range(current.getSize()))
            print(f"    ({theta!r}, {length!r}, {arm!r}, {'true' if wrapped else 'false'}),")


if __name__ == "__main__":
    main()
