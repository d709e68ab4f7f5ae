//! Counting what a control loop refuses or corrects without flooding its log: a [`Tally`] counts
//! events of one kind and writes at most one line a second, with the count since the line
//! before, the count in all and the sender of the last one.

use std::time::{Duration, Instant};

use tellegen_msgs::{Header, Source, keys};

/// Events of one kind (messages ignored for one reason, commands saturated): counted, and logged
/// at most once a second with the sender of the last one. Neither counting nor a due line
/// allocates beyond the formatting of the line itself.
#[derive(Debug, Default, Clone, PartialEq)]
pub struct Tally {
    count: u64,
    /// Since the last line.
    unlogged: u64,
    logged: Option<Instant>,
    from: Option<(Source, u16)>,
}

impl Tally {
    /// One more, from the sender of `header` (`None`: the loop's own, or the sender is not the
    /// point).
    pub fn note(&mut self, header: Option<&Header>) {
        self.count += 1;
        self.unlogged += 1;
        self.from = header.map(|h| (h.source, h.instance));
    }

    /// One more if `happened` (from the loop itself), and the line if one is due at `now`: for
    /// what a loop checks once a cycle.
    pub fn observe(&mut self, happened: bool, now: Instant, what: &str, things: &str) {
        if happened {
            self.note(None);
        }
        self.report(now, what, things);
    }

    /// How many in all.
    pub fn count(&self) -> u64 {
        self.count
    }

    /// The WARN line, if one is due at `now`: `what` happened to how many `things`.
    pub fn report(&mut self, now: Instant, what: &str, things: &str) {
        let due = self
            .logged
            .is_none_or(|t| now.duration_since(t) >= Duration::from_secs(1));
        if self.unlogged == 0 || !due {
            return;
        }
        match self.from {
            Some((source, instance)) => tracing::warn!(
                "{what}: {} {things}, the last from {}/{instance} ({} in all)",
                self.unlogged,
                keys::source_name(source),
                self.count
            ),
            None => tracing::warn!("{what}: {} {things} ({} in all)", self.unlogged, self.count),
        }
        self.unlogged = 0;
        self.logged = Some(now);
    }
}
