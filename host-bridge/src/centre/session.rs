//! A Zenoh session from the command line: `--zenoh-listen`, `--zenoh-connect` and
//! `--zenoh-config FILE` (a standard Zenoh JSON5 configuration), checked as every input.
//!
//! Without a file the session is a peer with multicast scouting off, listening where the
//! program's default says (a cab: `tcp/127.0.0.1:7447`) and connecting where told. A
//! listener off loopback needs a file (which should set the router's authentication and
//! access control: host-bridge/README.md), as the station needs a token there: a query on
//! `crane/<cab>/cmd` can put a fault into a cab with a person in the seat. A file that holds
//! a password or a private key must not be readable by others (`chmod 600`).

use std::io::Read;
use std::os::unix::fs::PermissionsExt;
use std::path::{Path, PathBuf};

/// A Zenoh session (for callers that hold one without depending on the crate).
pub use zenoh::Session;

/// A cab's default listener: Zenoh's port, on loopback only.
pub const CAB_LISTEN: &str = "tcp/127.0.0.1:7447";
/// Largest configuration file \[bytes\].
pub const MAX_CONFIG_BYTES: u64 = 64 * 1024;

/// The Zenoh options of a command.
#[derive(Debug, Clone, Default, clap::Args)]
pub struct ZenohOptions {
    /// Zenoh endpoint to listen on, e.g. tcp/127.0.0.1:7447 (repeatable; off loopback only
    /// with --zenoh-config).
    #[arg(long, value_name = "ENDPOINT")]
    pub zenoh_listen: Vec<String>,
    /// Zenoh endpoint to connect to, e.g. a centre's router tcp/10.0.0.2:7447 (repeatable).
    #[arg(long, value_name = "ENDPOINT")]
    pub zenoh_connect: Vec<String>,
    /// A Zenoh JSON5 configuration (mode, endpoints, authentication); the two options above
    /// replace its endpoints.
    #[arg(long, value_name = "FILE")]
    pub zenoh_config: Option<PathBuf>,
}

/// Why a Zenoh configuration cannot be had from the options.
#[derive(Debug)]
pub enum ConfigError {
    /// `--zenoh-config` is not a regular readable file.
    Input(crate::files::InputError),
    /// Its size cannot be read.
    Meta {
        /// The file.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// Longer than [`MAX_CONFIG_BYTES`].
    TooLong {
        /// The file.
        path: PathBuf,
        /// Its length \[bytes\].
        len: u64,
    },
    /// Not UTF-8 text, or not readable.
    Read {
        /// The file.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// It holds credentials and others may read it.
    Readable {
        /// The file.
        path: PathBuf,
        /// Its permission bits.
        mode: u32,
    },
    /// Zenoh does not accept it.
    Refused {
        /// The file.
        path: PathBuf,
        /// Zenoh's error.
        source: zenoh::Error,
    },
    /// A listener off loopback without a file.
    NotLoopback(String),
    /// Zenoh does not accept a setting (`what` names the option).
    Set {
        /// The option or setting.
        what: String,
        /// Zenoh's error.
        source: zenoh::Error,
    },
}

impl std::fmt::Display for ConfigError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Input(e) => write!(f, "--zenoh-config {e}"),
            Self::Meta { path, source } => write!(f, "--zenoh-config {}: {source}", path.display()),
            Self::TooLong { path, len } => write!(
                f,
                "--zenoh-config {}: {len} bytes; a configuration is at most {MAX_CONFIG_BYTES}",
                path.display()
            ),
            Self::Read { path, source } => {
                write!(f, "--zenoh-config {}: {source}; expected UTF-8 JSON5", path.display())
            }
            Self::Readable { path, mode } => write!(
                f,
                "--zenoh-config {}: it holds credentials and its mode {:o} lets others read them; chmod 600 {}",
                path.display(),
                mode & 0o777,
                path.display()
            ),
            Self::Refused { path, source } => write!(f, "--zenoh-config {}: {source}", path.display()),
            Self::NotLoopback(e) => write!(
                f,
                "--zenoh-listen {e}: not a loopback address: commands over Zenoh need the router's \
                 authentication and access control; give --zenoh-config FILE (host-bridge/README.md)"
            ),
            Self::Set { what, source } => write!(f, "{what}: {source}"),
        }
    }
}

impl std::error::Error for ConfigError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            Self::Input(e) => Some(e),
            Self::Meta { source, .. } | Self::Read { source, .. } => Some(source),
            Self::Refused { source, .. } | Self::Set { source, .. } => Some(&**source),
            Self::TooLong { .. } | Self::Readable { .. } | Self::NotLoopback(_) => None,
        }
    }
}

/// Why a Zenoh session does not open.
#[derive(Debug)]
pub struct OpenError {
    /// The options that set it up, in words (none: the default listener).
    pub options: Vec<String>,
    /// Zenoh's error.
    pub source: zenoh::Error,
}

impl std::fmt::Display for OpenError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let e = &self.source;
        if self.options.is_empty() {
            // Most often a second cab on one machine.
            return write!(
                f,
                "Zenoh session (the default listener {CAB_LISTEN}): {e}; another cab may listen there: \
                 give --zenoh-listen tcp/127.0.0.1:0 for a free port"
            );
        }
        write!(f, "Zenoh session ({}): {e}", self.options.join(", "))
    }
}

impl std::error::Error for OpenError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        Some(&*self.source)
    }
}

/// `tcp/HOST:PORT`'s host is a loopback address or `localhost`.
fn loopback(endpoint: &str) -> bool {
    let addr = endpoint.split_once('/').map_or(endpoint, |(_, a)| a);
    let addr = addr.split(['#', '?']).next().unwrap_or(addr);
    if let Ok(a) = addr.parse::<std::net::SocketAddr>() {
        return a.ip().is_loopback();
    }
    addr.rsplit_once(':').is_some_and(|(h, _)| h.eq_ignore_ascii_case("localhost"))
}

/// Reads `--zenoh-config FILE`: a regular file, at most 64 KiB, private when it holds
/// credentials, and a configuration Zenoh accepts.
pub fn read_config(path: &Path) -> Result<zenoh::Config, ConfigError> {
    let path_buf = || path.to_path_buf();
    let f = crate::files::open_input(path, "a Zenoh JSON5 configuration").map_err(ConfigError::Input)?;
    let meta = f.metadata().map_err(|source| ConfigError::Meta { path: path_buf(), source })?;
    if meta.len() > MAX_CONFIG_BYTES {
        return Err(ConfigError::TooLong { path: path_buf(), len: meta.len() });
    }
    let mut text = String::new();
    f.take(MAX_CONFIG_BYTES + 1)
        .read_to_string(&mut text)
        .map_err(|source| ConfigError::Read { path: path_buf(), source })?;
    let mode = meta.permissions().mode();
    let secret = ["password", "private_key"].iter().any(|k| text.contains(k));
    if secret && mode & 0o077 != 0 {
        return Err(ConfigError::Readable { path: path_buf(), mode });
    }
    zenoh::Config::from_json5(&text).map_err(|source| ConfigError::Refused { path: path_buf(), source })
}

impl ZenohOptions {
    /// The session's configuration; `default_listen` where neither the file nor
    /// `--zenoh-listen` says where to listen.
    pub fn config(&self, default_listen: &[&str]) -> Result<zenoh::Config, ConfigError> {
        let mut c = match &self.zenoh_config {
            Some(p) => read_config(p)?,
            None => {
                let mut c = zenoh::Config::default();
                set(&mut c, "mode", "\"peer\"", "mode")?;
                set(&mut c, "scouting/multicast/enabled", "false", "scouting")?;
                c
            }
        };
        let listen: Vec<String> = if !self.zenoh_listen.is_empty() {
            self.zenoh_listen.clone()
        } else if self.zenoh_config.is_none() {
            default_listen.iter().map(|s| s.to_string()).collect()
        } else {
            Vec::new()
        };
        for e in &listen {
            if self.zenoh_config.is_none() && !loopback(e) {
                return Err(ConfigError::NotLoopback(e.clone()));
            }
        }
        if !listen.is_empty() {
            let v = serde_json::to_string(&listen).unwrap_or_default();
            set(&mut c, "listen/endpoints", &v, &format!("--zenoh-listen {}", listen.join(" ")))?;
        }
        if !self.zenoh_connect.is_empty() {
            let v = serde_json::to_string(&self.zenoh_connect).unwrap_or_default();
            set(
                &mut c,
                "connect/endpoints",
                &v,
                &format!("--zenoh-connect {}", self.zenoh_connect.join(" ")),
            )?;
        }
        Ok(c)
    }

    /// Where the session listens and connects, in words (for the program's stderr).
    pub fn describe(&self, default_listen: &[&str]) -> String {
        let listen: Vec<String> = if !self.zenoh_listen.is_empty() {
            self.zenoh_listen.clone()
        } else if self.zenoh_config.is_none() {
            default_listen.iter().map(|s| s.to_string()).collect()
        } else {
            Vec::new()
        };
        let mut parts = Vec::new();
        if !listen.is_empty() {
            parts.push(format!("listening on {}", listen.join(" ")));
        }
        if !self.zenoh_connect.is_empty() {
            parts.push(format!("connecting to {}", self.zenoh_connect.join(" ")));
        }
        if let Some(p) = &self.zenoh_config {
            parts.push(format!("as {} says", p.display()));
        }
        parts.join(", ")
    }
}

/// Opens a session with `c` (blocking: call it outside any runtime); the reason names the
/// options.
pub fn open(c: zenoh::Config, o: &ZenohOptions) -> Result<zenoh::Session, OpenError> {
    use zenoh::Wait;
    zenoh::open(c).wait().map_err(|source| {
        let mut what = Vec::new();
        if !o.zenoh_listen.is_empty() {
            what.push(format!("--zenoh-listen {}", o.zenoh_listen.join(" ")));
        }
        if !o.zenoh_connect.is_empty() {
            what.push(format!("--zenoh-connect {}", o.zenoh_connect.join(" ")));
        }
        if let Some(p) = &o.zenoh_config {
            what.push(format!("--zenoh-config {}", p.display()));
        }
        OpenError { options: what, source }
    })
}

fn set(c: &mut zenoh::Config, key: &str, json: &str, what: &str) -> Result<(), ConfigError> {
    c.insert_json5(key, json).map_err(|source| ConfigError::Set { what: what.into(), source })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn listeners_off_loopback_need_a_configuration() {
        for lo in ["tcp/127.0.0.1:7447", "tcp/[::1]:7447", "tcp/localhost:7447", "tcp/127.0.0.5:1"] {
            assert!(loopback(lo), "{lo}");
        }
        for far in ["tcp/0.0.0.0:7447", "tcp/[::]:7447", "tcp/10.0.0.2:7447", "tcp/crane.local:7447"] {
            assert!(!loopback(far), "{far}");
            let o = ZenohOptions { zenoh_listen: vec![far.into()], ..Default::default() };
            assert!(matches!(o.config(&[]), Err(ConfigError::NotLoopback(e)) if e == far), "{far}");
        }
        let o = ZenohOptions { zenoh_listen: vec!["nonsense".into()], ..Default::default() };
        assert!(
            matches!(o.config(&[]), Err(ConfigError::NotLoopback(_))),
            "an endpoint Zenoh cannot parse is not loopback either"
        );
        let o = ZenohOptions { zenoh_connect: vec!["tcp/10.0.0.2:7447".into()], ..Default::default() };
        assert!(o.config(&[CAB_LISTEN]).is_ok(), "connecting out is the router's to secure");
    }

    #[test]
    fn configuration_files_are_checked_like_any_input() {
        let d = std::env::temp_dir().join(format!("hb-zcfg-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        let write = |name: &str, body: &str, mode: u32| {
            let p = d.join(name);
            std::fs::write(&p, body).unwrap();
            std::fs::set_permissions(&p, std::fs::Permissions::from_mode(mode)).unwrap();
            p
        };
        let ok = write(
            "ok.json5",
            "{ mode: \"client\", connect: { endpoints: [\"tcp/127.0.0.1:7447\"] } }",
            0o644,
        );
        assert!(read_config(&ok).is_ok());
        let open = write(
            "open.json5",
            "{ transport: { auth: { usrpwd: { user: \"c\", password: \"p\" } } } }",
            0o644,
        );
        assert!(
            matches!(read_config(&open), Err(ConfigError::Readable { mode, .. }) if mode & 0o777 == 0o644)
        );
        let private = write(
            "private.json5",
            "{ transport: { auth: { usrpwd: { user: \"c\", password: \"p\" } } } }",
            0o600,
        );
        assert!(read_config(&private).is_ok());
        let bad = write("bad.json5", "{ mode: \"emperor\" }", 0o600);
        assert!(matches!(read_config(&bad), Err(ConfigError::Refused { .. })));
        assert!(matches!(read_config(&d), Err(ConfigError::Input(_))));
        let _ = std::fs::remove_dir_all(&d);
    }
}
