//! "Clear faults + reset" as the cab takes it: the injections released first; then, once
//! the cab's lever echo has read its e-stop loop closed for a while (the firmware takes a
//! reset only with the loop closed over its whole e-stop window, so a reset in the frame
//! that releases an injected e-stop is refused), the reset; then the mode the cab reaches,
//! or what keeps it from Ready, read from its state.

use super::{CommandError, CommandMsg, Source, StateMsg, Station};
use std::time::Duration;
use tokio::time::Instant;

/// The release must be on the bus within this.
const RELEASE_TIMEOUT: Duration = Duration::from_secs(2);
/// The e-stop loop must read closed within this.
const LOOP_TIMEOUT: Duration = Duration::from_millis(1500);
/// The loop reads closed this long before the reset [cab s] (above the e-stop window).
const LOOP_CLOSED_S: f64 = 0.1;
/// The cab must be Ready within this after the reset.
const READY_TIMEOUT: Duration = Duration::from_secs(3);

/// What keeps the cab in state `s` from Ready, in words (empty when nothing shows).
pub fn blockers(s: &StateMsg) -> Vec<String> {
    let mut v = Vec::new();
    if let Some(c) = &s.echo.instructor {
        if !c.inject.is_empty() {
            v.push(format!("injected: {}", c.inject.join(", ")));
        }
    }
    match s.echo.inputs {
        Some(i) => {
            if i.estop_open {
                v.push("e-stop loop open".into());
            }
            if !i.key {
                v.push("key switch off".into());
            }
        }
        None => v.push("no lever echo from the cab yet".into()),
    }
    if !s.host_ok {
        v.push("host link lost (the cab sees no heartbeat)".into());
    }
    let levers = [
        ("hoist", s.visual.lever_hoist),
        ("trolley", s.visual.lever_trolley),
        ("gantry", s.visual.lever_gantry),
    ];
    let off: Vec<String> =
        levers.iter().filter(|(_, x)| x.abs() > 0.01).map(|(n, x)| format!("{n} {x:+.2}")).collect();
    if !off.is_empty() {
        v.push(format!("levers not at zero: {}", off.join(", ")));
    } else if s.echo.inputs.is_some_and(|i| !i.zero_ok) {
        v.push("levers not at zero".into());
    }
    if !s.fault_names.is_empty() {
        v.push(format!("faults latched: {}", s.fault_names.join(", ")));
    }
    if s.mode_name == "PowerOn" {
        v.push("the cab is powering on".into());
    }
    v
}

fn ready(s: &StateMsg) -> bool {
    matches!(s.mode_name, "Ready" | "Running") && s.fault_names.is_empty()
}

/// Waits up to `limit` for a state that `f` accepts; the last state seen if none did.
async fn until(
    st: &Station,
    limit: Duration,
    mut f: impl FnMut(&StateMsg) -> bool,
) -> Result<StateMsg, StateMsg> {
    let (mut rx, _) = st.subscribe();
    let deadline = Instant::now() + limit;
    let mut last = st.last_state();
    loop {
        if let Some(s) = &last {
            if f(s) {
                return Ok(s.clone());
            }
        }
        let woke = tokio::time::timeout_at(deadline, rx.changed()).await;
        if !matches!(woke, Ok(Ok(()))) {
            return Err(last.unwrap_or_else(|| {
                StateMsg::new("", Default::default(), Default::default(), Default::default())
            }));
        }
        last = st.last_state();
    }
}

fn still(s: &StateMsg) -> CommandError {
    CommandError::Still { mode: s.mode_name, blockers: blockers(s) }
}

pub(super) async fn run(st: &Station, src: Source) -> Result<String, CommandError> {
    if st.last_state().is_none() {
        return Err(CommandError::NoState);
    }
    if st.settings().faults != 0 {
        st.command(&CommandMsg { inject: Some(Vec::new()), ..Default::default() }, src)?;
        until(st, RELEASE_TIMEOUT, |s| s.echo.instructor.as_ref().is_some_and(|c| c.inject.is_empty()))
            .await
            .map_err(|_| CommandError::ReleaseLate)?;
    }
    let mut closed_since = None;
    let s = until(st, LOOP_TIMEOUT, |s| {
        if s.echo.inputs.is_none_or(|i| i.estop_open) {
            closed_since = None;
            return false;
        }
        s.t - *closed_since.get_or_insert(s.t) >= LOOP_CLOSED_S
    })
    .await
    .map_err(|s| still(&s))?;
    if ready(&s) {
        return Ok(format!("{}, nothing to reset", s.mode_name));
    }
    st.command(&CommandMsg { reset: Some(true), ..Default::default() }, src)?;
    let s = until(st, READY_TIMEOUT, ready).await.map_err(|s| still(&s))?;
    Ok(s.mode_name.to_string())
}
