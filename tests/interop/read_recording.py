"""Reads a sonopeen recording (format 3, 4 and 5 for spinning shot, 6 for a sonotrode with an
amplitude profile, 7 for parts on the sonotrode) with the official `mcap` Python package and numpy,
decoding the records from the layouts documented in crates/sonopeen-record/FORMAT.md and
nothing else, and checks the result against `sonopeen info --json`. With parts, or in a prism
or mesh chamber, it also decodes the mesh attachments and checks every impact that names a
triangle against it: the centre lies σ/2 from the triangle's closest point. In format 4 it
turns every sphere's spin at every impulse by FORMAT.md's rule and checks the replayed spins
against the last keyframe's. At every sonotrode impact it checks that the centre lies σ/2
above the face, A₀ P(x, y) w(t), with P and w as FORMAT.md defines them; a part on the
sonotrode's triangle is checked where the sonotrode has carried it, s(t) above its place.

    python3 tests/interop/read_recording.py RUN.mcap INFO.json
"""
import json
import sys
import tomllib

import numpy as np
from mcap.reader import make_reader

COLLISION = np.dtype([("time_s", "<f8"), ("i", "<u4"), ("j", "<u4"), ("kind", "u1"), ("flags", "u1"), ("v", "<f8", 3)])
SPHERE = np.dtype([("r", "<f8", 3), ("v", "<f8", 3), ("t", "<f8"), ("last_collision", "<f8"), ("flags", "<u8")])
# Format 4: each sphere's record followed by its angular velocity, rad/s.
SPINNING_SPHERE = np.dtype(SPHERE.descr + [("spin", "<f8", 3)])
COUNTERS = np.dtype([("collisions", "<u8", 5), ("regularised", "<u8"), ("grazing", "<u8"),
                     ("pair_virial_m2_s", "<f8"), ("max_overlap_sigma", "<f8")])
KINDS = ["pair", "side_wall", "cover", "sonotrode", "part"]


def read_mesh(data):
    """A mesh attachment: u64 n, n x f64[3] vertices, u64 m, m x u32[3] triangles."""
    n = int(np.frombuffer(data[:8], "<u8")[0])
    vertices = np.frombuffer(data[8:8 + 24 * n], "<f8").reshape(n, 3)
    m = int(np.frombuffer(data[8 + 24 * n:16 + 24 * n], "<u8")[0])
    triangles = np.frombuffer(data[16 + 24 * n:], "<u4").reshape(m, 3)
    assert len(data) == 16 + 24 * n + 12 * m
    return vertices, triangles


def closest_point(p, a, b, c):
    """Ericson's closest point of triangle abc to p (Real-Time Collision Detection, 5.1.5)."""
    ab, ac, ap = b - a, c - a, p - a
    d1, d2 = ab @ ap, ac @ ap
    if d1 <= 0 and d2 <= 0:
        return a
    bp = p - b
    d3, d4 = ab @ bp, ac @ bp
    if d3 >= 0 and d4 <= d3:
        return b
    vc = d1 * d4 - d3 * d2
    if vc <= 0 and d1 >= 0 and d3 <= 0:
        return a + ab * (d1 / (d1 - d3))
    cp = p - c
    d5, d6 = ab @ cp, ac @ cp
    if d6 >= 0 and d5 <= d6:
        return c
    vb = d5 * d2 - d1 * d6
    if vb <= 0 and d2 >= 0 and d6 <= 0:
        return a + ac * (d2 / (d2 - d6))
    va = d3 * d6 - d5 * d4
    if va <= 0 and d4 - d3 >= 0 and d5 - d6 >= 0:
        return b + (c - b) * ((d4 - d3) / ((d4 - d3) + (d5 - d6)))
    denom = 1 / (va + vb + vc)
    return a + ab * (vb * denom) + ac * (vc * denom)


def cross(a, b):
    """a × b per axis, in the engine's order."""
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


def hold_normal(triangle, gas_side, sigma):
    """The unit normal into the gas of a face that holds spheres (FORMAT.md): z exactly for a
    level face, else the triangle's normal times gas_side."""
    a, b, c = triangle
    if max(a[2], b[2], c[2]) - min(a[2], b[2], c[2]) <= 1e-10 * sigma:
        return np.array([0.0, 0.0, 1.0])
    n = np.cross(b - a, c - a)
    return gas_side * n / np.linalg.norm(n)


class Replay:
    """Follows every sphere from the first keyframe by the flights of FORMAT.md (free, round
    the side wall's circle while sliding, or in the plane of the floor or face that holds it),
    as a reader without sonopeen would. `triangles(part, j)` gives a support's triangle."""

    def __init__(self, spheres, g, rw, half_sigma, triangles=None, kappa=None, friction=None):
        self.r = spheres["r"].copy()
        # Format 4: the spins, and κ of I = κ m (σ/2)²; None in format 3.
        self.w = spheres["spin"].copy() if kappa is not None else None
        self.kappa = kappa
        self.v = spheres["v"].copy()
        self.t = spheres["t"].copy()
        self.sliding = (spheres["flags"] & 1) != 0
        self.held = (spheres["flags"] & 2) != 0
        self.g, self.rw, self.half_sigma = g, rw, half_sigma
        self.triangles = triangles
        # The normal of each held sphere's support (None: the floor or not held), and its
        # part (−1: the cavity; None: the floor).
        self.m = [None] * len(spheres)
        self.part = [None] * len(spheres)
        for k, f in enumerate(spheres["flags"]):
            f = int(f)
            if f & 4:
                part = (f >> 8) & 0xFF
                self.part[k] = -1 if part == 255 else part
                self.m[k] = self.support_normal(self.part[k], f >> 32)
        # Format 5: held shot rolls or slips with its support's friction; `friction(part)`
        # gives the support's μ (None: no friction), part None the floor (the sonotrode's law).
        self.friction = friction

    def held_motion(self, i):
        """FORMAT.md, "Held shot with friction": the acceleration in the support's plane and
        the spin's rate of a held sphere, from its state at its time stamp; None without
        friction."""
        if self.friction is None or not self.held[i] or self.sliding[i]:
            return None
        mu = self.friction(self.part[i])
        if mu is None:
            return None
        m = self.m[i] if self.m[i] is not None else np.array([0.0, 0.0, 1.0])
        g, a, k = self.g, self.half_sigma, self.kappa
        if m[0] == 0.0 and m[1] == 0.0 and m[2] == 1.0:
            grav = np.zeros(3)
        else:
            gm = g * m[2]
            grav = np.array([gm * m[0], gm * m[1], -(g - gm * m[2])])
        press = g * m[2]
        n = -m
        w = cross(self.w[i], n)
        u = np.array([self.v[i][q] - 0.0 + a * w[q] for q in range(3)])
        un = u[0] * n[0] + u[1] * n[1] + u[2] * n[2]
        slip = u - un * n
        speed = np.sqrt(slip[0] * slip[0] + slip[1] * slip[1] + slip[2] * slip[2])
        gs = np.sqrt(grav[0] * grav[0] + grav[1] * grav[1] + grav[2] * grav[2])
        tol = 1e-9 * np.sqrt(2.0 * g * a)
        can_roll = mu * press * (1.0 + k) >= k * gs

        def turn(f):
            return cross(n, f) * (1.0 / (k * a))
        if speed <= tol and can_roll:
            acc = grav * (1.0 / (1.0 + k))
            return acc, turn(acc - grav)
        # The slip's direction, or down a slope too steep to roll on (|G| > 0 here).
        direction = slip / speed if speed > tol else grav / gs
        if np.isinf(mu):
            return grav, np.zeros(3)
        f = -mu * press * direction
        return grav + f, turn(f)

    def spin_at(self, i, t):
        motion = self.held_motion(i)
        if motion is None:
            return self.w[i].copy()
        return self.w[i] + motion[1] * (t - self.t[i])

    def support_normal(self, part, j):
        return hold_normal(self.triangles(part, j), -1.0 if part < 0 else 1.0, 2 * self.half_sigma)

    def at(self, i, t):
        dt = t - self.t[i]
        r, v = self.r[i].copy(), self.v[i].copy()
        m = self.m[i]
        motion = self.held_motion(i)
        if motion is not None:
            a = motion[0]
            return r + (v + 0.5 * a * dt) * dt, v + a * dt
        if self.held[i] and m is not None and m[2] != 1.0:
            gm = self.g * m[2]
            a = np.array([gm * m[0], gm * m[1], -(self.g - gm * m[2])])
            return r + (v + 0.5 * a * dt) * dt, v + a * dt
        g = 0.0 if self.held[i] else self.g
        z = r[2] + (v[2] - 0.5 * g * dt) * dt
        vz = v[2] - g * dt
        if self.sliding[i]:
            omega = (r[0] * v[1] - r[1] * v[0]) / self.rw**2
            phi = np.arctan2(r[1], r[0]) + omega * dt
            return (np.array([self.rw * np.cos(phi), self.rw * np.sin(phi), z]),
                    np.array([-omega * self.rw * np.sin(phi), omega * self.rw * np.cos(phi), vz]))
        return np.array([r[0] + v[0] * dt, r[1] + v[1] * dt, z]), np.array([v[0], v[1], vz])

    def apply(self, e, triangle=None, part=None):
        """Replays event e; `triangle` is the (a, b, c) it names, for an impact on one, of
        `part` (−1: the chamber's cavity). A sphere held after an event moves in its support's
        plane; where it is captured it is placed on its support: the floor (z = σ/2), or σ/2
        above the contact point along the face's normal; after a pair, its support takes the
        part of its velocity along that normal."""
        t, i, j, kind, flags = float(e["time_s"]), int(e["i"]), int(e["j"]), int(e["kind"]), int(e["flags"])
        ri, vi = self.at(i, t)
        if self.w is not None:
            # A held sphere's spin turns with its support's friction until the event.
            wi, wj = self.spin_at(i, t), self.spin_at(j, t) if kind == 0 else None
            self.w[i] = wi
            if kind == 0:
                self.w[j] = wj
        if self.w is not None and not flags & 2:
            # FORMAT.md, Spin: Δω = n × Δv / (κ σ/2) at every impulse, n from the centre into the
            # surface (from i to j for a pair, both spheres alike), from the positions at the event.
            if kind == 0:
                d = self.at(j, t)[0] - ri
                n, dv = d / np.sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]), e["v"]
            else:
                if triangle is not None:
                    d = closest_point(ri, *triangle) - ri
                    n = d / np.sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2])
                elif kind == 1:
                    rho = np.sqrt(ri[0] * ri[0] + ri[1] * ri[1])
                    n = np.array([ri[0] / rho, ri[1] / rho, 0.0])
                else:
                    n = np.array([0.0, 0.0, 1.0 if kind == 2 else -1.0])
                dv = e["v"] - vi
            dw = np.cross(n, dv) * (1.0 / (self.kappa * self.half_sigma))
            self.w[i] += dw
            if kind == 0:
                self.w[j] += dw
        mi = self.m[i] if (flags & 16) else None
        if kind == 0:
            rj, vj = self.at(j, t)
            vj = vj - e["v"]
            mj = self.m[j] if (flags & 32) else None
            if flags & 32:
                n = mj if mj is not None else np.array([0.0, 0.0, 1.0])
                vj = vj - (vj @ n) * n
            self.r[j], self.v[j], self.t[j], self.sliding[j], self.held[j] = rj, vj, t, (flags & 8) != 0, (flags & 32) != 0
            self.m[j] = mj
            if not flags & 32:
                self.part[j] = None
            vi = vi + e["v"]
            if flags & 16:
                n = mi if mi is not None else np.array([0.0, 0.0, 1.0])
                vi = vi - (vi @ n) * n
        else:
            vi = e["v"].copy()
        if flags & 16 and not self.held[i]:
            if triangle is not None:
                q = closest_point(ri, *triangle)
                mi = hold_normal(triangle, -1.0 if part < 0 else 1.0, 2 * self.half_sigma)
                ri = q + self.half_sigma * mi
                self.part[i] = part
            else:
                ri[2] = self.half_sigma
                self.part[i] = None
        if not flags & 16:
            self.part[i] = None
        self.r[i], self.v[i], self.t[i], self.sliding[i], self.held[i] = ri, vi, t, (flags & 4) != 0, (flags & 16) != 0
        self.m[i] = mi
        return ri


def main(path, info_path):
    info = json.load(open(info_path))
    assert COLLISION.itemsize == 42 and SPHERE.itemsize == 72 and COUNTERS.itemsize == 72
    assert SPINNING_SPHERE.itemsize == 96
    by_kind = np.zeros(5, dtype=np.int64)
    part_hits = []
    regularised = grazing = keyframes = stats = 0
    times = []
    last_keyframe = last_stats = None
    with open(path, "rb") as f:
        reader = make_reader(f)
        meta = {m.name: m.metadata for m in reader.iter_metadata()}
        version = meta["sonopeen"]["format_version"]
        assert version in ("3", "4", "5", "6", "7"), meta
        config = tomllib.loads(meta["sonopeen"]["config_toml"])
        # Formats 4 and 5 are runs that spin: friction on some restitution law. Format 5 has
        # format 4's layouts (and schema names), its held shot rolling with friction. Format 6
        # has format 5's, for a sonotrode with an amplitude profile, spinning or not (its
        # keyframes' spins are then zero). Format 7 has format 6's, with a part on the sonotrode.
        laws = list(config["restitution"].values()) + [p["restitution"] for p in config.get("parts", [])]
        spinning = any("friction" in law for law in laws)
        assert version in ("6", "7") or (version in ("4", "5")) == spinning, version
        mounted = [p.get("mount") == "sonotrode" for p in config.get("parts", [])]
        assert (version == "7") == any(mounted), version
        kappa = config["shot"].get("inertia_factor", 0.4) if spinning else None
        sphere_dtype = SPINNING_SPHERE if version in ("4", "5", "6", "7") else SPHERE
        layouts = "4" if version in ("5", "6", "7") else version

        def friction(part):
            """The μ of a held sphere's support: a part's law, the side wall's for the
            cavity (-1), the sonotrode's for the floor (None); None without friction."""
            r = config["restitution"]
            law = r["sonotrode"] if part is None else r["side_wall"] if part < 0 else config["parts"][part]["restitution"]
            return law.get("friction")
        rolls = friction if version in ("5", "6", "7") else None
        n = config["shot"]["count"]
        g = config.get("gravity", {}).get("g_m_s2", 9.81)
        sigma = config["shot"]["diameter_m"]
        first_spheres = replay = None
        worst_gap = worst_plate = 0.0
        plate = face(config)
        parts = config.get("parts", [])
        meshes = {a.name: read_mesh(a.data) for a in reader.iter_attachments()}
        # A prism's or mesh chamber's cavity: its side-wall and cover impacts name its triangles.
        cavity = meshes.get("chamber.mesh")
        assert (cavity is not None) == (config["domain"]["kind"] in ("prism", "mesh")), config["domain"]
        meshes = [meshes[f"parts/{k}.mesh"] for k in range(len(parts))]
        wall_hits = mounted_hits = 0

        def triangle_of(part, j):
            """Triangle j of part `part`'s mesh, or of the cavity's (part −1)."""
            vertices, triangles = cavity if part < 0 else meshes[part]
            return vertices[triangles[j]]
        for schema, channel, message in reader.iter_messages():
            data = message.data
            if channel.topic == "/collisions":
                assert schema.name == f"sonopeen.CollisionBlock.v{layouts}"
                count = int(np.frombuffer(data[:8], "<u8")[0])
                block = np.frombuffer(data[8:], dtype=COLLISION)
                assert len(block) == count
                if replay is None:
                    replay = Replay(first_spheres, g, config["domain"].get("radius_m", 0) - 0.5 * sigma, 0.5 * sigma, triangle_of, kappa, rolls)
                for e in block:
                    on_triangle = e["kind"] >= 4 or (e["kind"] in (1, 2) and e["j"] != 0xFFFFFFFF)
                    triangle, part = None, None
                    if on_triangle:
                        part = int(e["kind"]) - 4 if e["kind"] >= 4 else -1
                        triangle = triangle_of(part, int(e["j"]))
                        if part >= 0 and mounted[part]:
                            # Carried by the sonotrode: s(t) above its place (FORMAT.md, version 7).
                            triangle = triangle + np.array([0.0, 0.0, plate(0.0, 0.0, e["time_s"])])
                            mounted_hits += 1
                    r = replay.apply(e, triangle, part)
                    if on_triangle and (e["flags"] & 2) == 0:
                        a, b, c = triangle
                        gap = np.linalg.norm(r - closest_point(r, a, b, c)) - 0.5 * sigma
                        worst_gap = max(worst_gap, abs(gap))
                        wall_hits += e["kind"] < 4
                    elif e["kind"] in (1, 2):
                        assert cavity is None, "a wall impact in a mesh chamber names its triangle"
                    elif e["kind"] == 3 and (e["flags"] & 2) == 0:
                        worst_plate = max(worst_plate, abs(r[2] - 0.5 * sigma - plate(r[0], r[1], e["time_s"])))
                real = (block["flags"] & 2) == 0
                grazing += int((~real).sum())
                by_kind += np.bincount(np.minimum(block["kind"][real], 4), minlength=5)
                part_hits.append(block[real & (block["kind"] >= 4)])
                regularised += int(((block["flags"] & 1) != 0)[real].sum())
                times.append(block["time_s"][real])
                assert message.log_time == round(block["time_s"][0] * 1e9)
            elif channel.topic == "/keyframes":
                assert schema.name == f"sonopeen.Keyframe.v{layouts}"
                time_s = np.frombuffer(data[:8], "<f8")[0]
                counters = np.frombuffer(data[8:80], dtype=COUNTERS)[0]
                count = int(np.frombuffer(data[80:88], "<u8")[0])
                assert count == n
                spheres = np.frombuffer(data[88:], dtype=sphere_dtype)
                assert len(spheres) == n
                last_keyframe = (time_s, counters, spheres)
                if first_spheres is None:
                    first_spheres = spheres
                keyframes += 1
            elif channel.topic == "/stats":
                assert schema.name == f"sonopeen.RunStats.v{layouts}" and len(data) == 96
                last_stats = np.frombuffer(data[:24], "<f8"), np.frombuffer(data[24:], dtype=COUNTERS)[0]
                stats += 1
    times = np.concatenate(times)
    assert np.all(np.diff(times) >= 0), "events in time order"
    for k, name in enumerate(KINDS):
        assert by_kind[k] == info["by_kind"].get(name, 0), (name, by_kind[k], info["by_kind"])
    hits = np.concatenate(part_hits)
    for k, part in enumerate(parts):
        assert int((hits["kind"] == 4 + k).sum()) == info["by_part"][part["name"]]
    if cavity is not None:
        assert wall_hits == by_kind[1] + by_kind[2], (wall_hits, by_kind)
    # At each part or mesh-wall impact the replayed centre lies σ/2 from the triangle named.
    assert worst_gap < 1e-9 * sigma, worst_gap
    # At each sonotrode impact the replayed centre lies σ/2 above the face under it.
    assert worst_plate < 1e-9 * sigma, worst_plate
    assert by_kind.sum() == info["collisions"]
    assert regularised == info["regularised"] and grazing == info["grazing"]
    assert keyframes == info["keyframes"] and stats == info["stats_messages"]
    assert times[0] == info["first_event_s"] and times[-1] == info["last_event_s"]
    # The final keyframe's counters agree with the events decoded.
    t_key, counters, spheres = last_keyframe
    assert t_key == info["last_keyframe_s"]
    assert list(counters["collisions"]) == list(by_kind), (counters["collisions"], by_kind)
    # Kinetic energy from the keyframe's lazy states, flown to the keyframe's time, against
    # the statistics message written at the same instant: each sphere flown from its lazy
    # state (free, sliding, or held by the floor or a face, keyframe flags bits 0-2).
    (t_stats, ke_j, pe_j), _ = last_stats[0], last_stats[1]
    assert t_stats == t_key
    mass = config["shot"]["density_kg_m3"] * np.pi * sigma**3 / 6
    fresh = Replay(spheres, g, replay.rw, replay.half_sigma, triangle_of, kappa, rolls)
    now = [fresh.at(k, t_key) for k in range(n)]
    v = np.array([s[1] for s in now])
    z = np.array([s[0][2] for s in now])
    # The replay, run from the first keyframe through every event, lands on the last
    # keyframe's states.
    worst_position = max(np.abs(replay.at(k, t_key)[0] - now[k][0]).max() for k in range(n))
    assert worst_position < 1e-9 * sigma, worst_position
    spin_note = ""
    if kappa is not None:
        # The spins turned event by event from the first keyframe land on the last keyframe's.
        worst_spin = np.abs(replay.w - spheres["spin"]).max()
        scale = np.abs(spheres["spin"]).max()
        assert scale > 0 and worst_spin <= 1e-9 * scale, (worst_spin, scale)
        spin_note = f"; spins replayed from FORMAT.md within {worst_spin:.1e} rad/s of the last keyframe's (largest {scale:.1f} rad/s)"
    ke = 0.5 * mass * (v**2).sum()
    pe = mass * g * z.sum()
    assert abs(ke - ke_j) <= 1e-9 * ke_j, (ke, ke_j)
    assert abs(pe - pe_j) <= 1e-9 * abs(pe_j), (pe, pe_j)
    print(f"interop: {by_kind.sum()} collisions {dict(zip(KINDS, by_kind.tolist()))}, {keyframes} keyframes, "
          f"{stats} statistics, {len(hits)} part impacts ({mounted_hits} on parts on the sonotrode) and {wall_hits} on a mesh chamber's walls (worst gap {worst_gap:.1e} m), sonotrode impacts within {worst_plate:.1e} m of the face, {int(((spheres['flags'] & 2) != 0).sum())} spheres held by the floor or a face, "
          f"replayed positions within {worst_position:.1e} m of the last keyframe's; kinetic energy {ke:.6e} J at t = {t_key} s{spin_note}: all agree with sonopeen info")


def face(config):
    """The sonotrode's face from FORMAT.md ("The sonotrode's amplitude over its face"): its
    height at (x, y, t), A0 P(x/R_p, y/R_p) w(t), w the unit waveform."""
    s = config.get("sonotrode", {})
    a0, f, phase = s.get("amplitude_m", 25e-6), s.get("frequency_hz", 20e3), s.get("phase_rad", 0.0)
    waveform = s.get("waveform", "triangle")
    prof = s.get("profile", {"kind": "uniform"})
    radius = prof.get("radius_m", config["domain"].get("radius_m"))
    kind = prof["kind"]
    if kind == "uniform":
        ratio = lambda x, y: 1.0
    elif kind == "droop":
        a2, a4 = prof["a2"], prof.get("a4", 0.0)
        ratio = lambda x, y: 1.0 + a2 * (x * x + y * y) / radius**2 + a4 * ((x * x + y * y) / radius**2) ** 2
    elif kind == "polynomial":
        terms = [(t["x"], t["y"], t["c"]) for t in prof["terms"]]
        ratio = lambda x, y: sum(c * (x / radius) ** i * (y / radius) ** j for i, j, c in terms)
    else:
        rho2 = (np.array(prof["r_m"]) / radius) ** 2
        basis = np.stack([np.ones_like(rho2), rho2, rho2**2], axis=1)
        c0, c2, c4 = np.linalg.solve(basis.T @ basis, basis.T @ np.array(prof["ratio"]))
        ratio = lambda x, y: c0 + c2 * (x * x + y * y) / radius**2 + c4 * ((x * x + y * y) / radius**2) ** 2

    def w(t):
        u = f * t + phase / (2 * np.pi)
        if waveform == "sine":
            return -np.cos(2 * np.pi * u)
        k = np.floor(2 * u)
        x = 2 * u - k
        return -1 + 2 * x if k % 2 == 0 else 1 - 2 * x

    return lambda x, y, t: a0 * ratio(x, y) * w(t)


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2])
