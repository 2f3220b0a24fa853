//! Command rate limits: a token bucket per client (each WebSocket page; each address for
//! HTTP), so one client's flood is refused at its own door and never delays another's
//! command. Lever samples are not counted: they replace each other (only the newest is
//! sent) and are taken at most every [`LEVER_MIN_INTERVAL`].

use std::collections::HashMap;
use std::net::IpAddr;
use std::sync::Mutex;
use std::time::{Duration, Instant};

/// Commands a client may send per second, sustained.
pub const COMMANDS_PER_S: f64 = 20.0;
/// Commands a client may send at once.
pub const COMMAND_BURST: f64 = 20.0;
/// Commands a page may have waiting for its rate; further ones are refused at once.
pub const QUEUE_MAX: usize = 16;
/// A page's lever samples are taken at most this often; the newest one waits meanwhile.
pub const LEVER_MIN_INTERVAL: Duration = Duration::from_millis(5);
/// Addresses whose HTTP buckets are kept; beyond it the fullest (idlest) bucket goes.
pub const ADDRESSES_MAX: usize = 1024;

/// A token bucket.
#[derive(Debug, Clone, Copy)]
pub struct Bucket {
    tokens: f64,
    last: Instant,
}

impl Bucket {
    /// A full bucket.
    pub fn new(now: Instant) -> Bucket {
        Bucket { tokens: COMMAND_BURST, last: now }
    }

    fn refill(&mut self, now: Instant) {
        let dt = now.saturating_duration_since(self.last).as_secs_f64();
        self.tokens = (self.tokens + dt * COMMANDS_PER_S).min(COMMAND_BURST);
        self.last = now;
    }

    /// Takes one token if there is one; else how long until there is.
    pub fn take(&mut self, now: Instant) -> Result<(), Duration> {
        self.refill(now);
        if self.tokens >= 1.0 {
            self.tokens -= 1.0;
            Ok(())
        } else {
            Err(Duration::from_secs_f64((1.0 - self.tokens) / COMMANDS_PER_S))
        }
    }
}

/// Buckets by client address (HTTP: no connection outlives a request).
#[derive(Debug, Default)]
pub struct PerAddress {
    buckets: Mutex<HashMap<IpAddr, Bucket>>,
}

impl PerAddress {
    /// Takes one token for `ip`; how long to wait if none.
    pub fn take(&self, ip: IpAddr, now: Instant) -> Result<(), Duration> {
        let mut m = self.buckets.lock().unwrap_or_else(|e| e.into_inner());
        if !m.contains_key(&ip) && m.len() >= ADDRESSES_MAX {
            for b in m.values_mut() {
                b.refill(now);
            }
            let idlest = m.iter().max_by(|a, b| a.1.tokens.total_cmp(&b.1.tokens)).map(|(k, _)| *k);
            if let Some(k) = idlest {
                m.remove(&k);
            }
        }
        m.entry(ip).or_insert_with(|| Bucket::new(now)).take(now)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_burst_then_the_sustained_rate() {
        let t0 = Instant::now();
        let mut b = Bucket::new(t0);
        for _ in 0..COMMAND_BURST as usize {
            assert!(b.take(t0).is_ok());
        }
        let wait = b.take(t0).unwrap_err();
        assert!((wait.as_secs_f64() - 1.0 / COMMANDS_PER_S).abs() < 1e-9, "{wait:?}");
        assert!(b.take(t0 + wait).is_ok(), "one more after the wait");
        assert!(b.take(t0 + wait).is_err());
        // A second's rest refills the burst, no more.
        let later = t0 + Duration::from_secs(10);
        let n = (0..100).filter(|_| b.take(later).is_ok()).count();
        assert_eq!(n, COMMAND_BURST as usize);
    }

    #[test]
    fn addresses_have_their_own_buckets_and_the_table_is_bounded() {
        let p = PerAddress::default();
        let t0 = Instant::now();
        let a: IpAddr = "10.0.0.1".parse().unwrap();
        let b: IpAddr = "10.0.0.2".parse().unwrap();
        while p.take(a, t0).is_ok() {}
        assert!(p.take(b, t0).is_ok(), "a's flood leaves b alone");
        for k in 0..ADDRESSES_MAX as u32 + 10 {
            let _ = p.take(IpAddr::from(k.to_be_bytes()), t0);
        }
        assert!(p.buckets.lock().unwrap().len() <= ADDRESSES_MAX);
    }
}
