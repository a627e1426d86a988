"""Reads an .rrd file written by `sonopeen view` with Rerun's own Python reader (the
`rerun-sdk` package of the same version as the crate) and checks what the viewer will
show: every documented entity, one row per frame on the per-frame entities, and every
sphere in each frame of `chamber/spheres`.

Usage: python read_rrd.py FILE.rrd FRAMES SPHERES
"""

import sys
from collections import defaultdict

import rerun as rr
from rerun.experimental import RrdReader


def main() -> None:
    path, frames, spheres = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])
    reader = RrdReader(path)
    assert reader.recordings(), "no recording store"
    assert reader.blueprints(), "no blueprint store: the default layout is missing"
    rows: dict[str, int] = defaultdict(int)
    statics: set[str] = set()
    positions_per_row: set[int] = set()
    for chunk in reader.stream():
        entity = chunk.entity_path.lstrip("/")
        if chunk.is_static:
            statics.add(entity)
            continue
        rows[entity] += chunk.num_rows
        assert set(chunk.timeline_names) >= {"sim_time", "frame"}, (entity, chunk.timeline_names)
        if entity == "chamber/spheres":
            batch = chunk.to_record_batch()
            column = next(c for c in batch.schema.names if c.endswith("positions"))
            for row in batch.column(column).to_pylist():
                positions_per_row.add(len(row))
    per_frame = [
        "chamber/spheres",
        "chamber/cover_impacts",
        "chamber/sonotrode",
        "series/impact_rate/cover",
        "series/impact_rate/sonotrode",
        "series/kinetic_energy",
        "series/regularised",
    ]
    for entity in per_frame:
        assert rows[entity] == frames, f"{entity}: {rows[entity]} rows, expected {frames}"
    for entity in ["chamber", "chamber/side_wall", "chamber/cover", "chamber/sonotrode/plate", "legend"]:
        assert entity in statics, f"no static {entity}: {sorted(statics)}"
    assert positions_per_row == {spheres}, positions_per_row
    print(f"rerun {rr.__version__}: {path}: {frames} frames of {spheres} spheres, entities {sorted(set(rows) | statics)}")


if __name__ == "__main__":
    main()
