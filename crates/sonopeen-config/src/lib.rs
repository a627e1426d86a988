//! # sonopeen-config
//!
//! Turns TOML into a validated [`sonopeen_engine::Config`]: from a file, from one of the
//! presets shipped in `data/presets/` (compiled into the binary), and with any number of
//! `--set path.to.key=value` overrides applied on top.
//!
//! Every problem is reported with the key it concerns:
//!
//! ```
//! let err = sonopeen_config::load(
//!     sonopeen_config::Source::Preset("sec3.1-cw0.60"),
//!     &["restitution.side_wall.c=1.5".to_string()],
//! ).unwrap_err();
//! assert!(err.to_string().contains("restitution.side_wall.c"));
//! ```
//!
//! The schema is that of [`sonopeen_engine::config`]; every key is documented there, and
//! unknown keys are rejected.

#![forbid(unsafe_code)]

use sonopeen_engine::config::Domain;
use sonopeen_engine::{Config, ConfigError};
use sonopeen_geometry::TriMesh;
use std::path::{Component, Path, PathBuf};
use std::sync::Arc;
use toml::{Table, Value};

pub mod mesh;

mod generated {
    include!(concat!(env!("OUT_DIR"), "/presets.rs"));
}

/// A preset shipped with sonopeen.
#[derive(Clone, Copy, Debug)]
pub struct Preset {
    /// Name, as given to `--preset`.
    pub name: &'static str,
    /// The TOML text, with its comments citing the paper.
    pub toml: &'static str,
}

impl Preset {
    /// The preset's one-line description: its first comment line.
    pub fn description(&self) -> &'static str {
        self.toml.lines().find_map(|l| l.strip_prefix('#')).map(str::trim).unwrap_or("")
    }
}

/// Every preset, sorted by name.
pub fn presets() -> impl Iterator<Item = Preset> {
    generated::PRESETS.iter().map(|&(name, toml)| Preset { name, toml })
}

/// Where a configuration comes from.
#[derive(Clone, Copy, Debug)]
pub enum Source<'a> {
    /// A named preset.
    Preset(&'a str),
    /// A TOML file.
    File(&'a Path),
    /// TOML text (the origin is only used in messages).
    Text { toml: &'a str, origin: &'a str },
}

/// Why a configuration could not be loaded.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    #[error("unknown preset `{name}`; the presets are: {available}")]
    UnknownPreset { name: String, available: String },
    #[error("cannot read configuration file {path}: {reason}")]
    Io { path: PathBuf, reason: std::io::Error },
    #[error("{origin}: {message}")]
    Parse { origin: String, message: String },
    #[error("bad override `{arg}`: {why}")]
    Override { arg: String, why: String },
    #[error("`{field}` = {file:?}: {why}")]
    Mesh { field: String, file: String, why: String },
    #[error(transparent)]
    Invalid(#[from] ConfigError),
}

/// Looks up a preset by name.
pub fn preset(name: &str) -> Result<Preset, Error> {
    presets().find(|p| p.name == name).ok_or_else(|| Error::UnknownPreset {
        name: name.to_string(),
        available: presets().map(|p| p.name).collect::<Vec<_>>().join(", "),
    })
}

/// Reads a configuration, applies the overrides in order, reads the parts' mesh files,
/// and validates the result.
///
/// A part's mesh file is found relative to the configuration file's folder (a file), to
/// `data/presets/` (a preset: the meshes under `data/meshes/` are compiled in, like the
/// presets), or to the current folder (text).
pub fn load(source: Source<'_>, overrides: &[String]) -> Result<Config, Error> {
    let mut config = parse(source, overrides)?;
    let base = match source {
        Source::Preset(_) => MeshBase::Presets,
        Source::File(path) => MeshBase::Folder(path.parent().map(Path::to_path_buf).unwrap_or_default()),
        Source::Text { .. } => MeshBase::Folder(PathBuf::new()),
    };
    read_meshes(&mut config, &base)?;
    config.validate()?;
    Ok(config)
}

/// A recorded configuration with its parts' placed triangles, as the recording carries
/// them (one per part, in order), and a mesh chamber's placed cavity: no file is read.
/// Validated.
pub fn load_recorded(toml: &str, placed: Vec<TriMesh>, cavity: Option<TriMesh>) -> Result<Config, Error> {
    let mut config = parse(Source::Text { toml, origin: "recorded configuration" }, &[])?;
    match (&mut config.domain, cavity) {
        (Domain::Mesh(m), Some(c)) => m.placed = Arc::new(c),
        (Domain::Mesh(_), None) => {
            return Err(Error::Mesh {
                field: "domain.mesh".into(),
                file: String::new(),
                why: "the recording carries no chamber mesh".into(),
            });
        }
        _ => {}
    }
    if placed.len() != config.parts.len() {
        return Err(Error::Mesh {
            field: "parts".into(),
            file: String::new(),
            why: format!(
                "the configuration has {} parts but the recording carries {} meshes",
                config.parts.len(),
                placed.len()
            ),
        });
    }
    for (part, mesh) in config.parts.iter_mut().zip(placed) {
        part.placed = Arc::new(mesh);
    }
    config.validate()?;
    Ok(config)
}

/// Where the mesh files of a configuration's parts are.
enum MeshBase {
    Folder(PathBuf),
    Presets,
}

/// Reads each part's mesh file, and a mesh chamber's, checks it against `mesh_sha256` if
/// the configuration gives one (and records it otherwise), and places its triangles.
fn read_meshes(config: &mut Config, base: &MeshBase) -> Result<(), Error> {
    for (k, part) in config.parts.iter_mut().enumerate() {
        // An Almen strip is SAE J442's box, from its type: no file.
        let raw = match part.almen {
            Some(strip) if part.mesh.is_empty() => strip.mesh(),
            Some(strip) => {
                return Err(Error::Mesh {
                    field: format!("parts[{k}].mesh"),
                    file: part.mesh.clone(),
                    why: format!(
                        "an Almen strip (almen = \"{}\") is SAE J442's strip, built from its type: give no mesh",
                        strip.letter()
                    ),
                });
            }
            None => read_mesh(&format!("parts[{k}].mesh"), &part.mesh, &mut part.mesh_sha256, base)?,
        };
        part.placed = Arc::new(part.place(&raw));
    }
    if let Domain::Mesh(m) = &mut config.domain {
        let raw = read_mesh("domain.mesh", &m.mesh, &mut m.mesh_sha256, base)?;
        m.placed = Arc::new(m.place(&raw));
    }
    Ok(())
}

/// One mesh file as its triangles, its SHA-256 checked against (or stored into) `sha256`.
fn read_mesh(field: &str, file: &str, sha256: &mut String, base: &MeshBase) -> Result<TriMesh, Error> {
    let bad = |why: String| Error::Mesh { field: field.to_string(), file: file.to_string(), why };
    if file.is_empty() {
        return Err(bad("a mesh file (STL or OBJ) is required".into()));
    }
    let bytes = match base {
        MeshBase::Folder(dir) => {
            let path = dir.join(file);
            std::fs::read(&path).map_err(|e| bad(format!("cannot read {}: {e}", path.display())))?
        }
        MeshBase::Presets => embedded_mesh(file)
            .ok_or_else(|| {
                bad(format!(
                    "no such mesh under data/meshes/ (there are: {})",
                    generated::MESHES.iter().map(|m| m.0).collect::<Vec<_>>().join(", ")
                ))
            })?
            .to_vec(),
    };
    let sha = mesh::sha256(&bytes);
    if !sha256.is_empty() && !sha256.eq_ignore_ascii_case(&sha) {
        return Err(bad(format!("the file's SHA-256 is {sha}, not the {sha256} that mesh_sha256 requires")));
    }
    let raw = mesh::parse(&bytes, file).map_err(bad)?;
    *sha256 = sha;
    Ok(raw)
}

/// A mesh compiled in from `data/meshes/`, by its path relative to `data/presets/`.
fn embedded_mesh(relative: &str) -> Option<&'static [u8]> {
    let mut parts: Vec<String> = vec!["presets".into()];
    for c in Path::new(relative).components() {
        match c {
            Component::ParentDir => {
                parts.pop();
            }
            Component::Normal(x) => parts.push(x.to_string_lossy().into_owned()),
            _ => {}
        }
    }
    let key = parts.join("/");
    generated::MESHES.iter().find(|m| m.0 == key).map(|m| m.1)
}

/// Reads a configuration and applies the overrides, without reading mesh files or
/// validating: what [`load`] and [`load_recorded`] start from.
pub fn parse(source: Source<'_>, overrides: &[String]) -> Result<Config, Error> {
    let (text, origin) = match source {
        Source::Preset(name) => (preset(name)?.toml.to_string(), format!("preset {name}")),
        Source::File(path) => (
            std::fs::read_to_string(path).map_err(|reason| Error::Io { path: path.to_path_buf(), reason })?,
            path.display().to_string(),
        ),
        Source::Text { toml, origin } => (toml.to_string(), origin.to_string()),
    };
    let mut table: Table =
        toml::from_str(&text).map_err(|e| Error::Parse { origin: origin.clone(), message: e.to_string() })?;
    for arg in overrides {
        apply_override(&mut table, arg)?;
    }
    let what = if overrides.is_empty() { origin } else { format!("{origin} with overrides") };
    // Through serde_path_to_error, so that a value of the wrong type names its key
    // (`shot.diameter_m: invalid type: string "x", expected f64`), not only the document.
    serde_path_to_error::deserialize(Value::Table(table)).map_err(|e| {
        let path = e.path().to_string();
        let inner = e.into_inner().to_string();
        // toml adds the key on a line of its own for some errors; it is said once, first.
        let message = inner
            .lines()
            .map(str::trim)
            .filter(|l| !l.is_empty() && !l.starts_with("in `"))
            .collect::<Vec<_>>()
            .join(" ");
        let message = if path.is_empty() || path == "." { message } else { format!("`{path}`: {message}") };
        Error::Parse { origin: what, message }
    })
}

/// Applies one `path.to.key=value` override. The value is read as a TOML value (number,
/// boolean, string in quotes, array…); anything that does not parse as one is taken as a
/// bare string, so `--set domain.kind=periodic_box` works without quotes.
pub fn apply_override(table: &mut Table, arg: &str) -> Result<(), Error> {
    let bad = |why: &str| Error::Override { arg: arg.to_string(), why: why.to_string() };
    let (path, raw) = arg.split_once('=').ok_or_else(|| bad("expected path.to.key=value"))?;
    let keys: Vec<&str> = path.trim().split('.').collect();
    if keys.iter().any(|k| k.is_empty()) {
        return Err(bad("the key path has an empty segment"));
    }
    let raw = raw.trim();
    let value = match toml::from_str::<Table>(&format!("v = {raw}")) {
        Ok(mut t) => t.remove("v").expect("parsed key"),
        Err(_) => Value::String(raw.to_string()),
    };
    let (last, parents) = keys.split_last().expect("at least one key");
    let mut node = table;
    for (depth, key) in parents.iter().enumerate() {
        let entry = node.entry(key.to_string()).or_insert_with(|| Value::Table(Table::new()));
        node = entry
            .as_table_mut()
            .ok_or_else(|| bad(&format!("`{}` is a value, not a table", keys[..=depth].join("."))))?;
    }
    node.insert(last.to_string(), value);
    Ok(())
}

/// The configuration as TOML, as it is recorded with a run.
pub fn to_toml(config: &Config) -> String {
    toml::to_string(config).expect("a Config always serialises")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_preset_loads_and_validates() {
        let mut n = 0;
        for p in presets() {
            load(Source::Preset(p.name), &[]).unwrap_or_else(|e| panic!("{}: {e}", p.name));
            assert!(!p.description().is_empty(), "{} has no description", p.name);
            n += 1;
        }
        assert!(n >= 10);
    }

    #[test]
    fn overrides_apply_and_round_trip() {
        let c =
            load(Source::Preset("sec3.1-cw0.60"), &["shot.count=7".into(), "run.seed=99".into()]).unwrap();
        assert_eq!(c.shot.count, 7);
        assert_eq!(c.run.seed, 99);
        let again = load(Source::Text { toml: &to_toml(&c), origin: "x" }, &[]).unwrap();
        assert_eq!(again, c);
    }

    /// A part's name becomes part of file names: whatever the source (a file, `--set`, a
    /// recording's configuration, which all pass `Config::validate`), a name that is not one
    /// is refused naming `parts[k].name`.
    #[test]
    fn hostile_part_names_are_refused_naming_the_key() {
        let pin = preset("table1-n1000-pin").unwrap().toml;
        assert!(pin.contains("name = \"pin\""));
        for name in [
            "../../../tmp/evil3",
            "/tmp/evil",
            "a/b",
            "a\\\\b",
            "a\\u0000b",
            "a\\nb",
            "-rf",
            ".",
            "..",
            ".hidden",
            "ｐｉｎ",
            "",
        ] {
            let text = pin.replace("name = \"pin\"", &format!("name = \"{name}\""));
            let config = parse(Source::Text { toml: &text, origin: "test" }, &[]).unwrap();
            let e = config.validate().unwrap_err().to_string();
            assert!(e.contains("`parts[0].name`") && e.contains("A-Z, a-z, 0-9"), "{name}: {e}");
        }
        // From `--set` too, as a whole table.
        let set = format!(
            "parts=[{{ name = \"{}\", mesh = \"../meshes/pin.stl\", unit = \"mm\", restitution = {{ law = \"constant\", c = 0.6 }} }}]",
            "x".repeat(10_000)
        );
        let e = load(Source::Preset("table1-n1000"), &[set]).unwrap_err().to_string();
        assert!(e.contains("`parts[0].name`") && e.contains("10000 characters") && e.len() < 600, "{e}");
    }

    /// Walton's friction (issue 30): its keys round-trip, a law without them writes the keys
    /// it always wrote, and `tangential` beside `friction` is refused naming both.
    #[test]
    fn friction_keys_round_trip_and_exclude_tangential() {
        let rough = load(Source::Preset("table1-n1000-rough"), &[]).unwrap();
        assert!(rough.spins());
        let f = rough.restitution.side_wall.friction().unwrap();
        assert_eq!((f.mu, f.beta0), (0.092, 0.44));
        let text = to_toml(&rough);
        assert!(text.contains("friction = 0.092") && !text.contains("tangential"), "{text}");
        assert_eq!(load(Source::Text { toml: &text, origin: "x" }, &[]).unwrap(), rough);
        let plain = load(Source::Preset("table1-n1000"), &[]).unwrap();
        assert!(
            !plain.spins() && !to_toml(&plain).contains("friction") && !to_toml(&plain).contains("inertia")
        );
        for args in [
            vec!["restitution.cover.friction=0.2", "restitution.cover.beta0=0.3"],
            vec!["restitution.cover.beta0=0.3"],
        ] {
            let args: Vec<String> = args.into_iter().map(String::from).collect();
            let e = load(Source::Preset("table1-n1000"), &args).unwrap_err().to_string();
            assert!(e.contains("restitution.cover") && e.contains("tangential"), "{e}");
        }
        let e = load(Source::Preset("table1-n1000-rough"), &["restitution.pair.friction=-1".into()])
            .unwrap_err()
            .to_string();
        assert!(e.contains("restitution.pair.friction"), "{e}");
    }

    #[test]
    fn errors_name_the_field() {
        let cases = [
            ("restitution.side_wall.c=1.5", "restitution.side_wall.c"),
            ("shot.diameter_m=-0.003", "shot.diameter_m"),
            ("shot.count=100000", "shot.count"),
            ("shot.colour=3", "colour"),
            ("domain.height_m=0.001", "domain.height_m"),
            ("restitution.pair.law=elastic", "restitution.pair.law"),
        ];
        for (arg, field) in cases {
            let e = load(Source::Preset("sec3.1-cw0.60"), &[arg.to_string()]).unwrap_err().to_string();
            assert!(e.contains(field), "{arg}: {e}");
        }
        assert!(matches!(preset("nope"), Err(Error::UnknownPreset { .. })));
        assert!(matches!(
            load(Source::Preset("sec3.1-cw0.60"), &["novalue".into()]),
            Err(Error::Override { .. })
        ));
    }
}
