//! Prism and mesh chambers against the analytic chamber and kinetic theory.
//!
//! - The paper's cylinder as a fine mesh (data/meshes/cylinder.stl, preset
//!   `table1-n1000-cylinder-mesh`) reproduces the analytic chamber within error bars over
//!   the same simulated time: the collision rates by kind and N(R) on the cover, Table 1
//!   laws, N = 200, eight seeds each.
//! - Elastic, its energy changes only by the work of the vibrating plate, and with the
//!   plate at rest not at all.
//! - An elastic gas without gravity in a closed mesh box presses each face as the contact
//!   theorem says: p = kT ρ(σ/2), ρ(σ/2) the density of centres at contact.
//! - No sphere ever leaves a prism or a frustum-shaped chamber, nor overlaps its faces.

use sonopeen_engine::config::*;
use sonopeen_engine::event::FnSink;
use sonopeen_engine::{Collision, EventKind, Simulation};
use sonopeen_geometry::TriMesh;
use sonopeen_geometry::columns::ColumnIndex;
use sonopeen_tests::{ContactTheorem, ELASTIC, mesh_chamber, meshes};

/// Per-seed rates, s⁻¹: pair, side wall, cover, sonotrode, then N(R) on the cover in
/// 5 mm rings (mm⁻² s⁻¹).
fn rates(config: &Config, seeds: u64, duration: f64) -> Vec<Vec<f64>> {
    let rings: Vec<f64> = vec![0.0, 5.0, 10.0, 15.0, 20.0, 25.0, 30.0, 33.5];
    (1..=seeds)
        .map(|seed| {
            let mut c = config.clone();
            c.run.seed = seed;
            let mut sim = Simulation::new(&c).unwrap();
            sim.run_until(0.5, &mut ()).unwrap();
            let mut kinds = [0u64; 4];
            let mut ring = vec![0u64; rings.len() - 1];
            let mut sink = FnSink(|e: &Collision| {
                if e.grazing || e.kind == EventKind::Part {
                    return;
                }
                kinds[e.kind as usize] += 1;
                if e.kind == EventKind::Cover {
                    let r = 1e3 * e.after_i.r[0].hypot(e.after_i.r[1]);
                    let k = rings.partition_point(|&x| x <= r);
                    if k >= 1 && k < rings.len() {
                        ring[k - 1] += 1;
                    }
                }
            });
            sim.run_until(0.5 + duration, &mut sink).unwrap();
            assert!(sim.max_overlap_now() < 1e-9, "overlap {}", sim.max_overlap_now());
            let mut out: Vec<f64> = kinds.iter().map(|&k| k as f64 / duration).collect();
            for (k, &n) in ring.iter().enumerate() {
                let area = std::f64::consts::PI * (rings[k + 1].powi(2) - rings[k].powi(2));
                out.push(n as f64 / (area * duration));
            }
            out
        })
        .collect()
}

fn mean_and_error(samples: &[Vec<f64>], q: usize) -> (f64, f64) {
    let n = samples.len() as f64;
    let mean = samples.iter().map(|s| s[q]).sum::<f64>() / n;
    let var = samples.iter().map(|s| (s[q] - mean).powi(2)).sum::<f64>() / (n - 1.0);
    (mean, (var / n).sqrt())
}

#[test]
fn the_papers_cylinder_as_a_mesh_matches_the_analytic_chamber() {
    let set = |p: &str| {
        sonopeen_config::load(sonopeen_config::Source::Preset(p), &["shot.count=200".to_string()]).unwrap()
    };
    let analytic = set("table1-n1000");
    let mesh = set("table1-n1000-cylinder-mesh");
    assert!(matches!(mesh.domain, Domain::Mesh(_)));
    let (seeds, duration) = (8, 25.0);
    let a = rates(&analytic, seeds, duration);
    let m = rates(&mesh, seeds, duration);
    let names = [
        "pair",
        "side wall",
        "cover",
        "sonotrode",
        "N 0-5",
        "N 5-10",
        "N 10-15",
        "N 15-20",
        "N 20-25",
        "N 25-30",
        "N 30-33.5",
    ];
    let mut worst = Vec::new();
    for (q, name) in names.iter().enumerate() {
        let (ma, ea) = mean_and_error(&a, q);
        let (mm, em) = mean_and_error(&m, q);
        let z = (ma - mm) / (ea * ea + em * em).sqrt();
        eprintln!("{name:>10}: analytic {ma:.4} ± {ea:.4}, mesh {mm:.4} ± {em:.4} ({z:+.2} σ)");
        worst.push((z.abs(), *name));
    }
    let (z, name) = worst.iter().cloned().fold((0.0, ""), |a, b| if b.0 > a.0 { b } else { a });
    assert!(z < 4.0, "{name} differs by {z:.2} σ");
}

/// The kinetic and potential energy, J.
fn energy(sim: &Simulation) -> f64 {
    sim.kinetic_energy() + sim.potential_energy()
}

#[test]
fn an_elastic_mesh_chamber_changes_energy_only_by_the_plates_work() {
    let cyl =
        sonopeen_config::load(sonopeen_config::Source::Preset("table1-n1000-cylinder-mesh"), &[]).unwrap();
    let Domain::Mesh(m) = &cyl.domain else { unreachable!() };
    let mut c = mesh_chamber(200, (*m.placed).clone(), 9.81);
    // The plate at rest: energy conserved.
    let mut sim = Simulation::new(&c).unwrap();
    let e0 = energy(&sim);
    sim.run_until(2.0, &mut ()).unwrap();
    let walls = sim.counters().of(EventKind::SideWall) + sim.counters().of(EventKind::Cover);
    assert!(walls > 5_000, "{walls} wall impacts");
    assert!(((energy(&sim) - e0) / e0).abs() < 1e-10, "{} vs {e0}", energy(&sim));
    // The plate vibrating (Table 1's 25 µm at 20 kHz): the energy gained is the sum of the
    // kinetic energy each plate impact gives.
    c.sonotrode.amplitude_m = 25e-6;
    let mut sim = Simulation::new(&c).unwrap();
    let e0 = energy(&sim);
    let mass = c.shot.mass_kg();
    let mut work = 0.0;
    let mut sink = FnSink(|e: &Collision| {
        if e.kind == EventKind::Sonotrode {
            let sq = |v: [f64; 3]| v[0] * v[0] + v[1] * v[1] + v[2] * v[2];
            work += 0.5 * mass * (sq(e.after_i.v) - sq(e.v_i_before));
        }
    });
    sim.run_until(2.0, &mut sink).unwrap();
    assert!(work > 1e-3 * e0, "the plate did {work} J");
    let gained = energy(&sim) - e0;
    assert!((gained - work).abs() < 1e-9 * energy(&sim), "gained {gained} J, plate work {work} J");
}

#[test]
fn an_elastic_gas_in_a_mesh_box_presses_each_face_as_the_contact_theorem_says() {
    // A 30 mm cube of 200 spheres (φ = 0.105), no gravity, every surface elastic; the floor
    // is the plate at rest. For each face, over its central part (σ clear of the edges,
    // where corners change the contact density): the pressure, Σ 2 m v_n over the impacts
    // there per area and time, and the density of centres at contact, from the exact time
    // the centres spend in two slabs of δ = 0.1 mm beside it, extrapolated linearly to
    // contact. The contact theorem: p = kT ρ(σ/2), kT = 2 E / 3N.
    let (l, sigma, delta) = (0.030, 0.003, 1e-4);
    let mut c = mesh_chamber(200, meshes::cuboid([0.0; 3], [l; 3]), 0.0);
    c.run.seed = 3;
    let mut sim = Simulation::new(&c).unwrap();
    sim.run_until(1.0, &mut ()).unwrap();
    let t0 = sim.time();
    let duration = 400.0;
    let n = c.shot.count as usize;
    let mass = c.shot.mass_kg();
    let kt = 2.0 * sim.kinetic_energy() / (3.0 * n as f64);
    let (rho, edge) = (0.5 * sigma, 1.5 * sigma);
    // All six faces, the floor (the plate at rest) among them, the gas inside.
    let faces = (0..3).flat_map(|a| [(a, 0), (a, 1)]).collect();
    let mut theorem = ContactTheorem::new(&sim, [0.0; 3], [l; 3], true, faces, rho, delta, edge, mass);
    sim.run_until(t0 + duration, &mut FnSink(|e: &Collision| theorem.observe(e))).unwrap();
    let worst = theorem.ratios(&sim, kt).iter().fold(0.0f64, |w, r| w.max((r - 1.0).abs()));
    assert!(worst < 0.01, "the contact theorem fails by {worst}");
}

#[test]
fn no_sphere_leaves_a_prism_or_a_frustum_chamber() {
    // An elastic gas with gravity and a vibrating plate in a heptagonal prism and in a
    // frustum whose walls lean in (spheres hit them from below): every centre stays inside
    // the cavity and at least σ/2 from every face, over 10 s and ~10⁶ collisions each.
    let frustum = {
        let (b, t, h) = (0.03, 0.018, 0.04);
        let v = vec![
            [-b, -b, 0.0],
            [b, -b, 0.0],
            [b, b, 0.0],
            [-b, b, 0.0],
            [-t, -t, h],
            [t, -t, h],
            [t, t, h],
            [-t, t, h],
        ];
        let quads = [[0, 3, 2, 1], [4, 5, 6, 7], [0, 1, 5, 4], [1, 2, 6, 5], [2, 3, 7, 6], [3, 0, 4, 7]];
        TriMesh::new(v, quads.iter().flat_map(|q| [[q[0], q[1], q[2]], [q[0], q[2], q[3]]]).collect())
            .unwrap()
    };
    let prism = TriMesh::prism(7, 0.03, 0.04, 0.3);
    for (name, mesh) in [("prism", prism), ("frustum", frustum)] {
        mesh.check_closed().unwrap();
        // The paper's plate, inelastic pairs with the TC model, elastic walls: a steady gas.
        let mut c = mesh_chamber(300, mesh.clone(), 9.81);
        c.sonotrode.amplitude_m = 25e-6;
        c.restitution.pair = sonopeen_tests::surface(0.8, 1.0);
        c.collapse.tc_s = 1e-6;
        let mut sim = Simulation::new(&c).unwrap();
        let index = ColumnIndex::new(&mesh, 0.003);
        let mut worst: f64 = 0.0;
        for k in 1..=40 {
            sim.run_until(0.25 * k as f64, &mut ()).unwrap();
            for s in sim.states() {
                assert!(index.contains(s.r), "{name}: a centre left the chamber at {:?}", s.r);
            }
            worst = worst.max(sim.max_overlap_now());
        }
        let walls = sim.counters().of(EventKind::SideWall) + sim.counters().of(EventKind::Cover);
        eprintln!(
            "{name}: {} collisions, {walls} on the walls and cover, largest overlap {worst:e} σ",
            sim.counters().total()
        );
        assert!(sim.counters().total() > 500_000 && walls > 50_000, "{name}: {:?}", sim.counters());
        assert!(
            worst < 1e-9 && sim.counters().max_overlap_sigma < 1e-9,
            "{name}: overlap {worst} σ now, {} σ at a collision",
            sim.counters().max_overlap_sigma
        );
    }
}

#[test]
fn bad_chamber_meshes_are_refused_naming_the_problem() {
    let box_mesh = meshes::cuboid([-0.02, -0.02, 0.0], [0.02, 0.02, 0.04]);
    let open = TriMesh { vertices: box_mesh.vertices.clone(), triangles: box_mesh.triangles[2..].to_vec() };
    let raised = box_mesh.mapped(|p| [p[0], p[1], p[2] + 0.001]);
    let cases: Vec<(TriMesh, &str)> = vec![
        (open, "must be closed"),
        (box_mesh.flipped(), "normals point inwards"),
        (raised, "lowest point is at z = 0.001"),
        (TriMesh::default(), "no triangles were loaded"),
    ];
    for (mesh, want) in cases {
        let e = Simulation::new(&mesh_chamber(10, mesh, 9.81)).err().expect("refused");
        assert!(e.to_string().contains(want) && e.field == "domain.mesh", "{e}");
    }
    // Files: missing, not a mesh, an open mesh (the pin is closed, a tilted plate is not).
    let dir = std::env::temp_dir().join(format!("sonopeen-mesh-chamber-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("junk.stl"), b"solid nothing here").unwrap();
    let toml = |mesh: &str| {
        let mut t = sonopeen_config::to_toml(
            &sonopeen_config::load(sonopeen_config::Source::Preset("table1-n200"), &[]).unwrap(),
        );
        let start = t.find("[domain]").unwrap();
        let end = start + t[start..].find("\n[").unwrap() + 1;
        t.replace_range(
            start..end,
            &format!("[domain]\nkind = \"mesh\"\nmesh = \"{mesh}\"\nunit = \"mm\"\n\n"),
        );
        t
    };
    for (mesh, want) in [("nope.stl", "cannot read"), ("junk.stl", "junk.stl")] {
        let text = toml(mesh);
        let path = dir.join("chamber.toml");
        std::fs::write(&path, &text).unwrap();
        let e = sonopeen_config::load(sonopeen_config::Source::File(&path), &[]).unwrap_err().to_string();
        assert!(e.contains("domain.mesh") && e.contains(want), "{mesh}: {e}");
    }
    let mut prism = mesh_chamber(10, TriMesh::default(), 9.81);
    prism.domain = Domain::Prism { sides: 2, circumradius_m: 0.03, height_m: 0.04, rotate_deg: 0.0 };
    assert!(Simulation::new(&prism).err().unwrap().to_string().contains("3 to 4096 sides"));
    prism.domain = Domain::Prism { sides: 6, circumradius_m: 0.003, height_m: 0.04, rotate_deg: 0.0 };
    assert!(Simulation::new(&prism).err().unwrap().to_string().contains("apothem"));
    // A part outside a prism's cavity (inside its circumscribed circle).
    prism.domain = Domain::Prism { sides: 4, circumradius_m: 0.03, height_m: 0.04, rotate_deg: 0.0 };
    prism.parts = vec![sonopeen_engine::Part::from_placed(
        "corner",
        meshes::cuboid([0.018, 0.018, 0.01], [0.022, 0.022, 0.02]),
        ELASTIC,
    )];
    let e = Simulation::new(&prism).err().unwrap().to_string();
    assert!(e.contains("outside the chamber's cavity"), "{e}");
}
