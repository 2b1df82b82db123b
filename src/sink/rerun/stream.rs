//! Where a recording goes ([`RerunTarget`]) and opening the stream to it.

use std::fmt;
use std::path::PathBuf;

use rerun::{RecordingStream, RecordingStreamBuilder};

use super::RerunOptions;
use crate::error::{Error, Result};

/// Where a recording goes.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum RerunTarget {
    /// Write an `.rrd` file (`--rrd FILE`).
    Save(PathBuf),
    /// Spawn a viewer (the `rerun` executable on `PATH`, from
    /// `pip install rerun-sdk==0.36.3`) and stream to it; an already running
    /// viewer on the default port 9876 is reused.
    Spawn,
    /// Stream to a running viewer: `rerun+http://HOST:PORT/proxy`, or just
    /// `HOST:PORT`.
    Connect(String),
}

impl RerunTarget {
    /// The gRPC URL for [`RerunTarget::Connect`] (`HOST:PORT` completed to
    /// `rerun+http://HOST:PORT/proxy`); `None` for the other targets.
    pub fn connect_url(&self) -> Option<String> {
        match self {
            RerunTarget::Connect(addr) if addr.contains("://") => Some(addr.clone()),
            RerunTarget::Connect(addr) => Some(format!("rerun+http://{addr}/proxy")),
            _ => None,
        }
    }
}

impl fmt::Display for RerunTarget {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            RerunTarget::Save(p) => write!(f, "{}", p.display()),
            RerunTarget::Spawn => f.write_str("spawned viewer"),
            RerunTarget::Connect(_) => write!(f, "viewer at {}", self.connect_url().unwrap_or_default()),
        }
    }
}

pub(super) fn rerun_err(e: impl fmt::Display) -> Error {
    // Rerun messages can span lines (spawn errors list PATH); keep ours to one.
    Error::Rerun(e.to_string().lines().map(str::trim).filter(|l| !l.is_empty()).collect::<Vec<_>>().join("; "))
}

/// Open a recording stream for application `app_id` (the plant name) to
/// `target`, with `recording_id` (random when `None`).
///
/// Logging is enabled whatever the `RERUN` environment variable says: the
/// user asked for this recording explicitly.
///
/// # Errors
/// [`Error::Rerun`] when the file cannot be created (wrapped with its path),
/// the viewer cannot be spawned (`rerun` not on `PATH`), nothing listens at
/// the URL (checked with a 5 s TCP connect) or it is not a Rerun proxy URL.
pub fn open_stream(target: &RerunTarget, app_id: &str, recording_id: Option<&str>) -> Result<RecordingStream> {
    open_stream_with(target, app_id, &RerunOptions { recording_id: recording_id.map(str::to_string), ..Default::default() }, None)
}

/// Rerun's application id for `app_id`. Rerun takes ASCII letters and
/// digits, space and `_ - [ ] :`; any other character (a dot, `/`, non-ASCII)
/// becomes `-` and a 4-hex-digit hash of the original is appended
/// (`plant.v2` → `plant-v2` + hash), as are names over 180 bytes.
///
/// # Errors
/// [`Error::Rerun`] when `app_id` is empty.
pub fn application_id(app_id: &str) -> Result<rerun::ApplicationId> {
    rerun::ApplicationId::try_new(app_id).map_err(|_| Error::Rerun("the application id (plant name) must not be empty".into()))
}

pub(super) fn open_stream_with(
    target: &RerunTarget,
    app_id: &str,
    opts: &RerunOptions,
    started_ns: Option<i64>,
) -> Result<RecordingStream> {
    let mut b = RecordingStreamBuilder::new(application_id(app_id)?).enabled(true);
    if let Some(id) = &opts.recording_id {
        // Setting an id turns the recording properties off; we want them.
        b = b.recording_id(id.as_str()).send_properties(true);
    }
    if let Some(name) = &opts.recording_name {
        b = b.recording_name(name.as_str());
    }
    if let Some(ns) = started_ns {
        b = b.recording_started(rerun::components::Timestamp::from(ns));
    }
    match target {
        RerunTarget::Save(path) => b.save(path).map_err(|e| rerun_err(e).at_path(path)),
        RerunTarget::Spawn => {
            // Wait until the viewer listens, so nothing queues up unsent.
            let spawn = rerun::SpawnOptions { wait_for_bind: true, ..Default::default() };
            let rec = b.spawn_opts(&spawn).map_err(|e| match e {
                rerun::RecordingStreamError::SpawnViewer(rerun::SpawnError::ExecutableNotFoundInPath { .. }) => Error::Rerun(
                    "no `rerun` viewer on PATH; hint: install it with `pip install rerun-sdk==0.36.3`, or write a file with --rrd".into(),
                ),
                e => rerun_err(e),
            })?;
            // A viewer that cannot open a window (no display) exits at once.
            listening(&format!("127.0.0.1:{}", spawn.port)).map_err(|why| {
                Error::Rerun(format!(
                    "the spawned viewer is not listening on port {} ({why}; no display?); hint: write a file with --rrd and open it with `rerun FILE` where there is one",
                    spawn.port
                ))
            })?;
            Ok(rec)
        }
        RerunTarget::Connect(_) => {
            let url = target.connect_url().unwrap_or_default();
            let host_port = url.split_once("://").map_or(url.as_str(), |(_, rest)| rest).split('/').next().unwrap_or_default();
            listening(host_port).map_err(|why| {
                Error::Rerun(format!(
                    "no Rerun viewer at {url} ({why}); hint: start one with `rerun`, spawn one with --rerun, or write a file with --rrd"
                ))
            })?;
            b.connect_grpc_opts(url).map_err(rerun_err)
        }
    }
}

/// Whether something accepts TCP connections at `host_port` (5 s timeout
/// per address), to fail fast: the gRPC sink would otherwise retry for ever
/// while the data queues up. The error is the reason, for the message.
fn listening(host_port: &str) -> std::result::Result<(), String> {
    use std::net::{TcpStream, ToSocketAddrs};
    let mut why = String::from("no address");
    for a in host_port.to_socket_addrs().map_err(|e| e.to_string())? {
        match TcpStream::connect_timeout(&a, std::time::Duration::from_secs(5)) {
            Ok(_) => return Ok(()),
            Err(e) => why = e.to_string(),
        }
    }
    Err(why)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn connect_urls_are_completed() {
        assert_eq!(RerunTarget::Connect("127.0.0.1:9876".into()).connect_url().unwrap(), "rerun+http://127.0.0.1:9876/proxy");
        assert_eq!(RerunTarget::Connect("rerun+http://h:1/proxy".into()).connect_url().unwrap(), "rerun+http://h:1/proxy");
    }
}
