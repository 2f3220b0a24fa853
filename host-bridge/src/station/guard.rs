//! What every request must pass before a route sees it, as a Jupyter server does:
//!
//! - `Host` names this station: a loopback name or the address the client connected to
//!   (so a DNS name rebound to 127.0.0.1 by a web page gets nothing);
//! - a WebSocket upgrade and every request that is not GET or HEAD come from the station's
//!   own origin (`Origin` equal to `http://` + `Host`), or carry no `Origin` at all (curl,
//!   the bridge's tools: browsers always send one there); `Origin: null` is foreign;
//! - a POST's body is `application/json` (a form, multipart or `text/plain` post is what a
//!   foreign page can send without asking);
//!
//! and every answer carries a Content-Security-Policy without inline script, no framing
//! and no sniffing.

use axum::extract::Request;
use axum::http::{header, HeaderMap, HeaderValue, Method, StatusCode};
use axum::middleware::Next;
use axum::response::{IntoResponse, Response};
use std::net::{IpAddr, SocketAddr};

/// The connection a request came on (put into each request by the listener).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Conn {
    /// The station's end: the address the client connected to.
    pub local: SocketAddr,
    /// The client's end.
    pub peer: SocketAddr,
}

/// The station's Content-Security-Policy: its own script, style and connections only.
pub const CSP: &str = "default-src 'none'; script-src 'self'; style-src 'self'; img-src 'self'; \
                       connect-src 'self'; base-uri 'none'; form-action 'none'; frame-ancestors 'none'";

/// Why a request is refused before any route sees it.
#[derive(Debug, Clone, PartialEq)]
pub enum GuardError {
    /// `Host` with another port than the station's.
    Port {
        /// The `Host` header.
        host: String,
        /// The station's end of the connection.
        local: SocketAddr,
    },
    /// `Host` naming something other than this station.
    Host {
        /// The `Host` header.
        host: String,
        /// The station's end of the connection.
        local: SocketAddr,
    },
    /// An `Origin` other than the station's own.
    Origin {
        /// The `Origin` header.
        origin: String,
        /// The station's own origin.
        own: String,
    },
    /// A body that does not say it is JSON.
    ContentType(String),
}

impl std::fmt::Display for GuardError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let host = |f: &mut std::fmt::Formatter<'_>, host: &str, why: &dyn std::fmt::Display, local| {
            write!(
                f,
                "Host {host:?} {why}; this station answers to localhost, 127.0.0.1, [::1] and {local} \
                 (a DNS name is refused: a foreign page could rebind it to this address)"
            )
        };
        match self {
            Self::Port { host: h, local } => host(f, h, &format_args!("is not port {}", local.port()), local),
            Self::Host { host: h, local } => host(f, h, &"is not this station", local),
            Self::Origin { origin, own } => {
                write!(f, "Origin {origin:?} is not this station's ({own}); commands come from the station's own page")
            }
            Self::ContentType(ct) => write!(f, "Content-Type {ct:?}: expected application/json"),
        }
    }
}

impl std::error::Error for GuardError {}

/// `host` (a `Host` header) names the station reached at `local`: `localhost`, a loopback
/// address, or `local`'s own address, with `local`'s port (or none when that is 80).
pub fn host_allowed(host: &str, local: SocketAddr) -> Result<(), GuardError> {
    let (name, port) = match host.rsplit_once(':') {
        Some((n, p)) if !p.contains(']') => (n, Some(p)),
        _ => (host, None),
    };
    match port.map(str::parse::<u16>) {
        None if local.port() == 80 => {}
        Some(Ok(p)) if p == local.port() => {}
        _ => return Err(GuardError::Port { host: host.into(), local }),
    }
    let name = name.trim_start_matches('[').trim_end_matches(']');
    if name.eq_ignore_ascii_case("localhost") {
        return Ok(());
    }
    match name.parse::<IpAddr>() {
        Ok(ip) if ip.is_loopback() || ip == local.ip() => Ok(()),
        _ => Err(GuardError::Host { host: host.into(), local }),
    }
}

/// The request's `Origin` (if any) is the station's own: `http://` + its `Host`.
pub fn origin_allowed(origin: Option<&HeaderValue>, host: &str) -> Result<(), GuardError> {
    let Some(o) = origin else { return Ok(()) };
    let o = o.to_str().unwrap_or("");
    let own = format!("http://{host}");
    if o.eq_ignore_ascii_case(&own) {
        Ok(())
    } else {
        Err(GuardError::Origin { origin: o.into(), own })
    }
}

/// The body is JSON by its `Content-Type` (parameters such as `charset` allowed).
pub fn json_body(headers: &HeaderMap) -> Result<(), GuardError> {
    let ct = headers.get(header::CONTENT_TYPE).and_then(|v| v.to_str().ok()).unwrap_or("");
    let media = ct.split(';').next().unwrap_or("").trim();
    if media.eq_ignore_ascii_case("application/json") {
        Ok(())
    } else {
        Err(GuardError::ContentType(ct.into()))
    }
}

fn refuse(code: StatusCode, why: impl std::fmt::Display) -> Response {
    (code, format!("{why}\n")).into_response()
}

/// The checks of this module, then the route, then the headers.
pub async fn guard(req: Request, next: Next) -> Response {
    let mut resp = match check(&req) {
        Ok(()) => next.run(req).await,
        Err(r) => r,
    };
    let h = resp.headers_mut();
    h.insert(header::CONTENT_SECURITY_POLICY, HeaderValue::from_static(CSP));
    h.insert(header::X_CONTENT_TYPE_OPTIONS, HeaderValue::from_static("nosniff"));
    h.insert(header::X_FRAME_OPTIONS, HeaderValue::from_static("DENY"));
    h.insert(header::REFERRER_POLICY, HeaderValue::from_static("no-referrer"));
    h.insert(header::CACHE_CONTROL, HeaderValue::from_static("no-store"));
    resp
}

fn check(req: &Request) -> Result<(), Response> {
    let Some(conn) = req.extensions().get::<Conn>().copied() else {
        return Err(refuse(StatusCode::INTERNAL_SERVER_ERROR, "no connection information"));
    };
    let host = req.headers().get(header::HOST).and_then(|v| v.to_str().ok()).unwrap_or("");
    if host.is_empty() {
        return Err(refuse(StatusCode::BAD_REQUEST, "no Host header"));
    }
    host_allowed(host, conn.local).map_err(|e| refuse(StatusCode::FORBIDDEN, e))?;
    let upgrade = req.headers().contains_key(header::UPGRADE);
    let safe = matches!(*req.method(), Method::GET | Method::HEAD);
    if upgrade || !safe {
        origin_allowed(req.headers().get(header::ORIGIN), host)
            .map_err(|e| refuse(StatusCode::FORBIDDEN, e))?;
    }
    if *req.method() == Method::POST {
        json_body(req.headers()).map_err(|e| refuse(StatusCode::UNSUPPORTED_MEDIA_TYPE, e))?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hosts_loopback_names_and_the_address_connected_to() {
        let lo: SocketAddr = "127.0.0.1:8080".parse().unwrap();
        for ok in ["127.0.0.1:8080", "localhost:8080", "LOCALHOST:8080", "[::1]:8080", "127.0.0.2:8080"] {
            assert_eq!(host_allowed(ok, lo), Ok(()), "{ok}");
        }
        for bad in ["127.0.0.1:80", "127.0.0.1", "attacker.example", ""] {
            assert_eq!(host_allowed(bad, lo), Err(GuardError::Port { host: bad.into(), local: lo }), "{bad}");
        }
        for bad in ["attacker.example:8080", "10.0.0.5:8080"] {
            assert_eq!(host_allowed(bad, lo), Err(GuardError::Host { host: bad.into(), local: lo }), "{bad}");
        }
        let lan: SocketAddr = "10.0.0.5:80".parse().unwrap();
        assert_eq!(host_allowed("10.0.0.5", lan), Ok(()));
        assert_eq!(host_allowed("10.0.0.5:80", lan), Ok(()));
        assert_eq!(
            host_allowed("crane.local", lan),
            Err(GuardError::Host { host: "crane.local".into(), local: lan })
        );
        let v6: SocketAddr = "[fe80::1]:8080".parse().unwrap();
        assert_eq!(host_allowed("[fe80::1]:8080", v6), Ok(()));
    }

    #[test]
    fn origins_only_the_stations_own_or_none() {
        let h = |s: &'static str| HeaderValue::from_static(s);
        assert_eq!(origin_allowed(None, "127.0.0.1:8080"), Ok(()));
        assert_eq!(origin_allowed(Some(&h("http://127.0.0.1:8080")), "127.0.0.1:8080"), Ok(()));
        for bad in ["null", "http://attacker.example", "http://127.0.0.1:8081", "https://127.0.0.1:8080", ""]
        {
            assert_eq!(
                origin_allowed(Some(&h(bad)), "127.0.0.1:8080"),
                Err(GuardError::Origin { origin: bad.into(), own: "http://127.0.0.1:8080".into() }),
                "{bad}"
            );
        }
    }

    #[test]
    fn bodies_must_say_json() {
        let mut h = HeaderMap::new();
        assert_eq!(json_body(&h), Err(GuardError::ContentType(String::new())), "none");
        for bad in [
            "text/plain",
            "application/x-www-form-urlencoded",
            "multipart/form-data; boundary=x",
            "application/jsonp",
        ] {
            h.insert(header::CONTENT_TYPE, HeaderValue::from_static(bad));
            assert_eq!(json_body(&h), Err(GuardError::ContentType(bad.into())), "{bad}");
        }
        h.insert(header::CONTENT_TYPE, HeaderValue::from_static("application/json; charset=utf-8"));
        assert_eq!(json_body(&h), Ok(()));
    }
}
