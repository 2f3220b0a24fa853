//! Norms: the distribution of each score of the scripted expert flying a drill over many
//! seeds of wind, gusts and lever noise, and a trainee's move as a percentile of it.
//!
//! A norm is keyed by the drill's name and the assists on (sorted, comma-separated); a new
//! set replaces the old one. Every score is better lower, so a move's percentile is the
//! share of the expert's runs that did better than it (ties counted half): 0 beats every
//! expert run, 50 is the expert's median, 100 is worse than all of them.

use protocol::MoveScore;
use rusqlite::{params, Connection, OptionalExtension};
use std::collections::HashMap;

/// The `MoveScore` fields a norm holds, in the order shown.
pub const FIELDS: [&str; 7] =
    ["cycle_time", "max_swing", "residual_swing", "landing_speed", "align_error", "attempts", "collisions"];

/// Stores a norm set (in the writer's transaction), replacing the drill's earlier one with
/// the same assists; its id.
pub(crate) fn store(
    c: &Connection,
    drill: &str,
    assists: &str,
    runs: &[(u64, Vec<MoveScore>)],
) -> rusqlite::Result<i64> {
    c.execute("DELETE FROM norms WHERE drill = ?1 AND assists = ?2", params![drill, assists])?;
    let created =
        std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0.0, |d| d.as_secs_f64());
    c.execute(
        "INSERT INTO norms (drill, assists, runs, created) VALUES (?1, ?2, ?3, ?4)",
        params![drill, assists, runs.len() as i64, created],
    )?;
    let id = c.last_insert_rowid();
    let mut ins = c.prepare_cached(
        "INSERT INTO norm_values (norm_id, seed, n, field, value) VALUES (?1, ?2, ?3, ?4, ?5)",
    )?;
    for (seed, moves) in runs {
        for (i, m) in moves.iter().enumerate() {
            for f in FIELDS {
                if let Some(v) = super::assess::field(m, f) {
                    ins.execute(params![id, *seed as i64, i as i64 + 1, f, v])?;
                }
            }
        }
    }
    Ok(id)
}

/// A drill's norm: each move's and field's values, sorted.
#[derive(Debug, Clone, PartialEq)]
pub struct Norm {
    /// The set's id.
    pub id: i64,
    /// Expert runs in it.
    pub runs: i64,
    values: HashMap<(i64, String), Vec<f64>>,
}

impl Norm {
    /// The sorted values of move `n` (1-based) and `field`.
    pub fn values(&self, n: i64, field: &str) -> Option<&[f64]> {
        self.values.get(&(n, field.to_string())).map(Vec::as_slice)
    }

    /// `v`'s percentile among move `n`'s `field` values.
    pub fn percentile(&self, n: i64, field: &str, v: f64) -> Option<f64> {
        self.values(n, field).map(|s| percentile(s, v))
    }
}

/// The percentile of `v` in `sorted` (ascending): 100 × (values below + half the equal
/// ones) / all; 50 for an empty set.
pub fn percentile(sorted: &[f64], v: f64) -> f64 {
    if sorted.is_empty() {
        return 50.0;
    }
    let below = sorted.partition_point(|x| *x < v);
    let upto = sorted.partition_point(|x| *x <= v);
    100.0 * (below as f64 + 0.5 * (upto - below) as f64) / sorted.len() as f64
}

/// The latest norm of `drill` with `assists`, if one was stored.
pub fn load(c: &Connection, drill: &str, assists: &str) -> rusqlite::Result<Option<Norm>> {
    let head: Option<(i64, i64)> = c
        .query_row(
            "SELECT id, runs FROM norms WHERE drill = ?1 AND assists = ?2 ORDER BY id DESC LIMIT 1",
            params![drill, assists],
            |r| Ok((r.get(0)?, r.get(1)?)),
        )
        .optional()?;
    let Some((id, runs)) = head else { return Ok(None) };
    let mut values: HashMap<(i64, String), Vec<f64>> = HashMap::new();
    let mut q = c.prepare_cached(
        "SELECT n, field, value FROM norm_values WHERE norm_id = ?1 ORDER BY n, field, value",
    )?;
    let rows =
        q.query_map([id], |r| Ok((r.get::<_, i64>(0)?, r.get::<_, String>(1)?, r.get::<_, f64>(2)?)))?;
    for row in rows {
        let (n, f, v) = row?;
        values.entry((n, f)).or_default().push(v);
    }
    Ok(Some(Norm { id, runs, values }))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn percentiles_count_ties_half_and_run_from_0_to_100() {
        let s = [1.0, 2.0, 2.0, 3.0];
        assert_eq!(percentile(&s, 0.5), 0.0);
        assert_eq!(percentile(&s, 2.0), 50.0);
        assert_eq!(percentile(&s, 2.5), 75.0);
        assert_eq!(percentile(&s, 9.0), 100.0);
        assert_eq!(percentile(&[], 1.0), 50.0);
    }
}
