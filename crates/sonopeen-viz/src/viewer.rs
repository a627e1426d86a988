//! Finding a viewer: the `rerun` executable to spawn, or one listening to connect to.
//!
//! The Rerun SDK and viewer make no compatibility promise across versions, so the viewer
//! to use is the one of the same version as the crate we link: the PyPI package
//! `rerun-sdk==0.36.3` installs it as `rerun`.

use crate::VizError;
use std::net::{TcpStream, ToSocketAddrs};
use std::path::PathBuf;
use std::time::Duration;

/// The version of the Rerun SDK linked, and of the viewer that matches it.
pub const RERUN_VERSION: &str = "0.36.3";

/// The `rerun` executable on PATH, if there is one.
pub fn find_viewer() -> Option<PathBuf> {
    let name = format!("rerun{}", std::env::consts::EXE_SUFFIX);
    std::env::split_paths(&std::env::var_os("PATH")?).map(|dir| dir.join(&name)).find(|p| p.is_file())
}

/// Spawn options for the viewer found on PATH, or a clear error when there is none. A
/// viewer of another version is used, with a warning.
pub(crate) fn spawn_options() -> Result<rerun::SpawnOptions, VizError> {
    let path = find_viewer()
        .ok_or(VizError::ViewerNotFound { executable: "rerun".into(), version: RERUN_VERSION })?;
    if let Some(found) = viewer_version(&path)
        && !found.contains(RERUN_VERSION)
    {
        eprintln!(
            "warning: the Rerun viewer at {} is `{found}`, this build streams with Rerun {RERUN_VERSION}; if the \
             viewer misreads the stream, install the matching one with `pip install rerun-sdk=={RERUN_VERSION}`",
            path.display()
        );
    }
    Ok(rerun::SpawnOptions {
        executable_path: Some(path.to_string_lossy().into_owned()),
        ..Default::default()
    })
}

/// What `rerun --version` prints, first line.
fn viewer_version(path: &std::path::Path) -> Option<String> {
    let out = std::process::Command::new(path).arg("--version").output().ok()?;
    String::from_utf8(out.stdout).ok()?.lines().next().map(|l| l.trim().to_owned())
}

/// The host:port of a Rerun gRPC URL (`rerun+http://HOST:PORT/proxy`, `rerun+https://…`).
pub(crate) fn url_address(url: &str) -> Result<String, VizError> {
    let bad = || VizError::BadUrl { url: url.to_owned() };
    let rest = ["rerun+http://", "rerun+https://", "rerun://", "http://", "https://"]
        .iter()
        .find_map(|p| url.strip_prefix(p))
        .ok_or_else(bad)?;
    let host_port = rest.split('/').next().filter(|h| !h.is_empty()).ok_or_else(bad)?;
    if !rest[host_port.len()..].starts_with("/proxy") {
        return Err(bad());
    }
    Ok(if host_port.contains(':') { host_port.to_owned() } else { format!("{host_port}:9876") })
}

/// Fails with a clear message when nothing accepts connections at `url`: the SDK would
/// otherwise buffer the stream and drop it at the end without a word.
pub(crate) fn check_listening(url: &str) -> Result<(), VizError> {
    let addr = url_address(url)?;
    let no = |why: String| VizError::NoViewerAt { url: url.to_owned(), why, version: RERUN_VERSION };
    let addrs: Vec<_> = addr.to_socket_addrs().map_err(|e| no(e.to_string()))?.collect();
    let mut last = String::from("no address");
    for a in addrs {
        match TcpStream::connect_timeout(&a, Duration::from_secs(2)) {
            Ok(_) => return Ok(()),
            Err(e) => last = e.to_string(),
        }
    }
    Err(no(last))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn urls_give_their_address() {
        assert_eq!(url_address("rerun+http://127.0.0.1:9876/proxy").unwrap(), "127.0.0.1:9876");
        assert_eq!(url_address("rerun+http://viewer.lan/proxy").unwrap(), "viewer.lan:9876");
        assert!(matches!(url_address("127.0.0.1:9876"), Err(VizError::BadUrl { .. })));
        assert!(matches!(url_address("rerun+http://127.0.0.1:9876/"), Err(VizError::BadUrl { .. })));
    }

    #[test]
    fn nothing_listening_is_a_clear_error() {
        // Bind and drop, so that the port is known to be free.
        let port = std::net::TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port();
        let url = format!("rerun+http://127.0.0.1:{port}/proxy");
        let e = check_listening(&url).unwrap_err().to_string();
        assert!(e.contains(&url) && e.contains("rerun-sdk==0.36.3"), "{e}");
    }
}
