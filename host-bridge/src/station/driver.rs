//! Who drives: one page holds the levers at a time, the others are view-only until the
//! instructor hands over (the holder releases them, or a page takes them over, which puts
//! them to zero first). A scenario's lever series holds them while it lasts. A client
//! without a page (an HTTP tool, a Zenoh query) may send levers only while nobody holds them.

use serde::Serialize;

/// Who sends a command.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Source {
    /// A page on the WebSocket, by its client number.
    Page(u64),
    /// An HTTP request (a tool such as curl).
    Http,
    /// A query on the cab's `crane/<cab>/cmd` over Zenoh (the centre, a user's script).
    Remote,
    /// The run's scenario file.
    Scenario,
}

impl std::fmt::Display for Source {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Source::Page(n) => write!(f, "page {n}"),
            Source::Http => f.write_str("HTTP client"),
            Source::Remote => f.write_str("Zenoh client"),
            Source::Scenario => f.write_str("scenario"),
        }
    }
}

/// Who holds the levers.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[serde(tag = "holder", rename_all = "lowercase")]
pub enum Holder {
    /// Nobody.
    Free,
    /// A page.
    Page {
        /// Its client number.
        client: u64,
    },
    /// The scenario's lever series, until this cab time \[s\].
    Scenario {
        /// Cab time \[s\].
        until: f64,
    },
}

impl Holder {
    /// In words, for the refusal and the debrief.
    pub fn describe(&self) -> String {
        match self {
            Holder::Free => "nobody".into(),
            Holder::Page { client } => format!("page {client}"),
            Holder::Scenario { until } => format!("the scenario's lever series (until {until:.1} s)"),
        }
    }
}

/// Why a client may not move or take the levers.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum DriverError {
    /// A take while a scenario's series holds them.
    Held(Holder),
    /// A move by a client that does not hold them.
    ViewOnly(Holder),
    /// A move by a page while nobody holds them: it takes them first.
    NotTaken,
}

impl std::fmt::Display for DriverError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Held(h) => write!(f, "the levers are held by {}", h.describe()),
            Self::ViewOnly(h) => write!(f, "view only: the levers are held by {}", h.describe()),
            Self::NotTaken => {
                f.write_str("view only: nobody holds the levers; take them first ({\"drive\":\"take\"})")
            }
        }
    }
}

impl std::error::Error for DriverError {}

/// The levers' ownership.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Driver {
    holder: Holder,
}

impl Default for Driver {
    fn default() -> Self {
        Driver { holder: Holder::Free }
    }
}

impl Driver {
    /// The holder now.
    pub fn holder(&self) -> Holder {
        self.holder
    }

    /// A page connects: it drives if nobody does. True when it took the levers.
    pub fn connect(&mut self, client: u64) -> bool {
        if self.holder == Holder::Free {
            self.holder = Holder::Page { client };
            return true;
        }
        false
    }

    /// A page takes the levers over (the instructor hands over); false while a scenario
    /// drives them.
    pub fn take(&mut self, client: u64) -> Result<bool, DriverError> {
        match self.holder {
            Holder::Scenario { .. } => Err(DriverError::Held(self.holder)),
            Holder::Page { client: c } if c == client => Ok(false),
            _ => {
                self.holder = Holder::Page { client };
                Ok(true)
            }
        }
    }

    /// The holding page hands the levers back (also when it goes). True when it held them.
    pub fn release(&mut self, client: u64) -> bool {
        if self.holder == (Holder::Page { client }) {
            self.holder = Holder::Free;
            return true;
        }
        false
    }

    /// A scenario's lever series holds the levers until `until`, or (none) stops holding.
    pub fn script(&mut self, until: Option<f64>) {
        match until {
            Some(until) => self.holder = Holder::Scenario { until },
            None if matches!(self.holder, Holder::Scenario { .. }) => self.holder = Holder::Free,
            None => {}
        }
    }

    /// Whether `who` may move the levers now; the reason if not.
    pub fn may_drive(&self, who: Source) -> Result<(), DriverError> {
        match (who, self.holder) {
            (Source::Page(c), Holder::Page { client }) if c == client => Ok(()),
            (Source::Http | Source::Remote, Holder::Free) => Ok(()),
            (Source::Page(_), Holder::Free) => Err(DriverError::NotTaken),
            (_, h) => Err(DriverError::ViewOnly(h)),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn one_page_drives_the_others_view_until_handed_over() {
        let mut d = Driver::default();
        assert!(d.connect(1), "the first page drives");
        assert!(!d.connect(2), "a second page only views");
        assert_eq!(d.may_drive(Source::Page(1)), Ok(()));
        assert_eq!(d.may_drive(Source::Page(2)), Err(DriverError::ViewOnly(Holder::Page { client: 1 })));
        assert_eq!(
            d.may_drive(Source::Http),
            Err(DriverError::ViewOnly(Holder::Page { client: 1 })),
            "a tool cannot move a held lever"
        );
        assert!(!d.release(2), "only the holder releases");
        assert_eq!(d.take(2), Ok(true), "the instructor hands over");
        assert_eq!(d.may_drive(Source::Page(1)), Err(DriverError::ViewOnly(Holder::Page { client: 2 })));
        assert!(d.release(2));
        assert_eq!(d.holder(), Holder::Free);
        assert_eq!(d.may_drive(Source::Http), Ok(()));
        assert_eq!(d.may_drive(Source::Page(1)), Err(DriverError::NotTaken));
    }

    #[test]
    fn a_scenario_series_holds_the_levers_while_it_lasts() {
        let mut d = Driver::default();
        d.connect(1);
        d.script(Some(55.0));
        let held = Holder::Scenario { until: 55.0 };
        assert_eq!(d.may_drive(Source::Page(1)), Err(DriverError::ViewOnly(held)));
        assert_eq!(d.take(1), Err(DriverError::Held(held)));
        assert!(!d.release(1));
        d.script(None);
        assert_eq!(d.holder(), Holder::Free);
    }
}
