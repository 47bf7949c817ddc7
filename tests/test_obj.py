"""OBJ mesh reading."""

from __future__ import annotations

import numpy as np
import pytest

import animkit
from animkit import ParseError
from animkit.io.obj import parse_obj

QUAD = """# a unit quad
o quad
v 0 0 0
v 1 0 0
v 1 1 0
v 0 1 0 0.5 0.5 0.5
vt 0 0
vt 1 0
vt 1 1
vt 0 1
vn 0 0 2
f 1/1/1 2/2/1 3/3/1 4/4/1
"""


def test_polygon_uv_normal_and_split():
    m = parse_obj(QUAD, "q.obj")
    assert m.faces.shape == (2, 3) and m.num_vertices == 4
    assert np.allclose(m.normals, [[0, 0, 1]] * 4)  # normalised
    assert np.allclose(m.uvs[2], [1, 1])
    # the same position with two different UVs becomes two vertices
    two = parse_obj(QUAD + "vt 0.5 0.5\nf 1/5/1 3/3/1 4/4/1\n")
    assert two.num_vertices == 5


def test_positions_only_keeps_file_order_and_negative_indices(tmp_path):
    text = "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 5 5 5\nf -4 -3 -2\n"
    m = parse_obj(text)
    assert m.num_vertices == 4 and np.array_equal(m.faces, [[0, 1, 2]])
    p = tmp_path / "t.obj"
    p.write_text(text)
    assert animkit.load(p).num_vertices == 4


@pytest.mark.parametrize(
    "bad, line",
    [("v 0 0\n", 1), ("v 0 0 0\nf 1 2 3\n", 2), ("v 0 0 0\nf 1 x 1\n", 2), ("bogus 1\n", 1)],
)
def test_errors(bad, line):
    with pytest.raises(ParseError) as e:
        parse_obj(bad, "b.obj")
    assert e.value.line == line
