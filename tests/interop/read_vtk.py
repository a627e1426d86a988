"""Reads a part's VTK file (as sonopeen-analyse report writes it for ParaView) with meshio, an
independent reader of the legacy VTK format, and checks it against the part's triangle table.

    python3 tests/interop/read_vtk.py part_pin_impacts.vtk part_pin_triangles.csv
"""
import csv
import sys

import meshio
import numpy as np


def main(vtk_path, table_path):
    mesh = meshio.read(vtk_path)
    triangles = mesh.get_cells_type("triangle")
    rows = list(csv.DictReader(open(table_path)))
    assert len(triangles) == len(rows), (len(triangles), len(rows))
    impacts = np.concatenate(mesh.cell_data["impacts"]).ravel()
    table = np.array([float(r["impacts"]) for r in rows])
    # Impacts on an edge or a vertex are shared between its triangles: fractions.
    assert np.allclose(impacts, table, rtol=1e-12, atol=1e-12), "per-triangle impacts differ"
    density = np.concatenate(mesh.cell_data["density_per_mm2_s"]).ravel()
    area = np.array([float(r["area_mm2"]) for r in rows])
    # The areas of the triangles from the VTK points (mm) agree with the table's.
    p = mesh.points[triangles]
    vtk_area = 0.5 * np.linalg.norm(np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]), axis=1)
    assert np.allclose(vtk_area, area, rtol=1e-9), "areas differ"
    # density × area is the same multiple (1 / the window) of the impacts on every triangle.
    hit = impacts > 0
    ratio = density[hit] * area[hit] / impacts[hit]
    assert np.allclose(ratio, ratio[0], rtol=1e-12), "density is not impacts / (area × window)"
    print(f"vtk interop: {len(triangles)} triangles, {int(impacts.sum())} impacts, fields {sorted(mesh.cell_data)}: agree with the table")


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2])
