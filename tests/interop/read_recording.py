"""Reads a sonopeen recording with the official `mcap` Python package and numpy, decoding
the records from the layouts documented in crates/sonopeen-record/FORMAT.md and nothing
else, and checks the result against `sonopeen info --json`.

    python3 tests/interop/read_recording.py RUN.mcap INFO.json
"""
import json
import sys
import tomllib

import numpy as np
from mcap.reader import make_reader

COLLISION = np.dtype([("time_s", "<f8"), ("i", "<u4"), ("j", "<u4"), ("kind", "u1"), ("flags", "u1"), ("v", "<f8", 3)])
SPHERE = np.dtype([("r", "<f8", 3), ("v", "<f8", 3), ("t", "<f8"), ("last_collision", "<f8"), ("flags", "<u8")])
COUNTERS = np.dtype([("collisions", "<u8", 4), ("regularised", "<u8"), ("grazing", "<u8"),
                     ("pair_virial_m2_s", "<f8"), ("max_overlap_sigma", "<f8")])
KINDS = ["pair", "side_wall", "cover", "sonotrode"]


def main(path, info_path):
    info = json.load(open(info_path))
    assert COLLISION.itemsize == 42 and SPHERE.itemsize == 72 and COUNTERS.itemsize == 64
    by_kind = np.zeros(4, dtype=np.int64)
    regularised = grazing = keyframes = stats = 0
    times = []
    last_keyframe = last_stats = None
    with open(path, "rb") as f:
        reader = make_reader(f)
        meta = {m.name: m.metadata for m in reader.iter_metadata()}
        assert meta["sonopeen"]["format_version"] == "1", meta
        config = tomllib.loads(meta["sonopeen"]["config_toml"])
        n = config["shot"]["count"]
        for schema, channel, message in reader.iter_messages():
            data = message.data
            if channel.topic == "/collisions":
                assert schema.name == "sonopeen.CollisionBlock.v1"
                count = int(np.frombuffer(data[:8], "<u8")[0])
                block = np.frombuffer(data[8:], dtype=COLLISION)
                assert len(block) == count
                real = (block["flags"] & 2) == 0
                grazing += int((~real).sum())
                by_kind += np.bincount(block["kind"][real], minlength=4)
                regularised += int(((block["flags"] & 1) != 0)[real].sum())
                times.append(block["time_s"][real])
                assert message.log_time == round(block["time_s"][0] * 1e9)
            elif channel.topic == "/keyframes":
                assert schema.name == "sonopeen.Keyframe.v1"
                time_s = np.frombuffer(data[:8], "<f8")[0]
                counters = np.frombuffer(data[8:72], dtype=COUNTERS)[0]
                count = int(np.frombuffer(data[72:80], "<u8")[0])
                assert count == n
                spheres = np.frombuffer(data[80:], dtype=SPHERE)
                assert len(spheres) == n
                last_keyframe = (time_s, counters, spheres)
                keyframes += 1
            elif channel.topic == "/stats":
                assert schema.name == "sonopeen.RunStats.v1" and len(data) == 88
                last_stats = np.frombuffer(data[:24], "<f8"), np.frombuffer(data[24:], dtype=COUNTERS)[0]
                stats += 1
    times = np.concatenate(times)
    assert np.all(np.diff(times) >= 0), "events in time order"
    for k, name in enumerate(KINDS):
        assert by_kind[k] == info["by_kind"][name], (name, by_kind[k], info["by_kind"][name])
    assert by_kind.sum() == info["collisions"]
    assert regularised == info["regularised"] and grazing == info["grazing"]
    assert keyframes == info["keyframes"] and stats == info["stats_messages"]
    assert times[0] == info["first_event_s"] and times[-1] == info["last_event_s"]
    # The final keyframe's counters agree with the events decoded.
    t_key, counters, spheres = last_keyframe
    assert t_key == info["last_keyframe_s"]
    assert list(counters["collisions"]) == list(by_kind), (counters["collisions"], by_kind)
    # Kinetic energy from the keyframe's lazy states, flown to the keyframe's time, against
    # the statistics message written at the same instant. Horizontal speeds are constant in
    # flight, free or sliding on the wall (flags bit 0); only v_z changes.
    (t_stats, ke_j, pe_j), _ = last_stats[0], last_stats[1]
    assert t_stats == t_key
    g = config.get("gravity", {}).get("g_m_s2", 9.81)
    sigma = config["shot"]["diameter_m"]
    mass = config["shot"]["density_kg_m3"] * np.pi * sigma**3 / 6
    dt = t_key - spheres["t"]
    v = spheres["v"].copy()
    v[:, 2] -= g * dt
    z = spheres["r"][:, 2] + (spheres["v"][:, 2] - 0.5 * g * dt) * dt
    ke = 0.5 * mass * (v**2).sum()
    pe = mass * g * z.sum()
    assert abs(ke - ke_j) <= 1e-9 * ke_j, (ke, ke_j)
    assert abs(pe - pe_j) <= 1e-9 * abs(pe_j), (pe, pe_j)
    print(f"interop: {by_kind.sum()} collisions {dict(zip(KINDS, by_kind.tolist()))}, {keyframes} keyframes, "
          f"{stats} statistics; kinetic energy {ke:.6e} J at t = {t_key} s: all agree with sonopeen info")


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2])
