//! The log of what the access control refused.
//!
//! Zenoh's access control drops a refused message in the receiving process before any
//! subscriber sees it, and says so only at TRACE level, among TRACE lines for every message it
//! lets through (target [`ZENOH_ACL_TARGET`]). [`refusals`] is a tracing layer that reads that
//! target and passes on only the refusals, and the links whose certificate names no subject, as
//! WARN events of target [`TARGET`]: the first at once, then at most one a second, which counts
//! the refusals since the one before (those of the last second are written when it ends). A
//! flood of unauthorised messages cannot flood the log, and every refusal is counted in it.

use std::collections::HashMap;
use std::sync::{Arc, Mutex, PoisonError};
use std::time::{Duration, Instant};

use tracing::field::{Field, Visit};
use tracing::{Event, Level, Subscriber};
use tracing_subscriber::Layer;
use tracing_subscriber::filter::Targets;
use tracing_subscriber::layer::Context;

/// Where Zenoh's access control reports its decisions.
pub const ZENOH_ACL_TARGET: &str = "zenoh::net::routing::interceptor::access_control";
/// The target of the refusals passed on.
pub const TARGET: &str = "tellegen::access";
/// At most one refusal line per period.
const PERIOD: Duration = Duration::from_secs(1);

/// The layer: add it to the subscriber of a process whose sessions run access control, beside
/// the formatter. Only there: it turns on Zenoh's TRACE events of the access control, one per
/// message received, each formatted here (its cost on the control loops was not measured).
pub fn refusals<S>() -> impl Layer<S>
where
    S: Subscriber + for<'a> tracing_subscriber::registry::LookupSpan<'a>,
{
    Refusals {
        window: Arc::new(Mutex::new(Window {
            reported: None,
            count: 0,
            latest: String::new(),
            flush_pending: false,
        })),
        subjects: Mutex::new(HashMap::new()),
    }
    .with_filter(Targets::new().with_target(ZENOH_ACL_TARGET, Level::TRACE))
}

struct Refusals {
    window: Arc<Mutex<Window>>,
    /// The subject each zid was last seen as (at most [`MAX_SUBJECTS`]).
    subjects: Mutex<HashMap<String, String>>,
}

const MAX_SUBJECTS: usize = 1024;

struct Window {
    /// When the last line was written.
    reported: Option<Instant>,
    /// Refusals since.
    count: u64,
    /// The latest of them.
    latest: String,
    /// Whether a thread will write them when the period ends.
    flush_pending: bool,
}

impl<S: Subscriber> Layer<S> for Refusals {
    fn on_event(&self, event: &Event<'_>, _ctx: Context<'_, S>) {
        let mut message = Message(String::new());
        event.record(&mut message);
        let text = message.0;
        if text.contains("did not match any configured ACL subject") {
            tracing::warn!(target: TARGET, "access control: {text}");
            return;
        }
        let Some(refusal) = self.refusal(&text) else {
            return;
        };
        let now = Instant::now();
        let mut w = self.window.lock().unwrap_or_else(PoisonError::into_inner);
        w.count += 1;
        match w.reported {
            Some(t) if now.duration_since(t) < PERIOD => {
                // within the period: counted, and reported when it ends
                w.latest = refusal;
                if !w.flush_pending {
                    w.flush_pending = true;
                    let window = Arc::clone(&self.window);
                    let wait = PERIOD - now.duration_since(t);
                    std::thread::spawn(move || {
                        std::thread::sleep(wait);
                        let mut w = window.lock().unwrap_or_else(PoisonError::into_inner);
                        w.flush_pending = false;
                        w.report(Instant::now(), None);
                    });
                }
            }
            _ => w.report(now, Some(refusal)),
        }
    }
}

impl Window {
    /// Write the line for the refusals counted, the latest being `refusal` (else the one kept).
    fn report(&mut self, now: Instant, refusal: Option<String>) {
        let count = std::mem::take(&mut self.count);
        let latest = refusal.unwrap_or_else(|| std::mem::take(&mut self.latest));
        if count == 0 {
            return;
        }
        self.reported = Some(now);
        tracing::warn!(
            target: TARGET,
            refused = count,
            "access control refused {count} message(s) since its last report; the latest: {latest}"
        );
    }
}

thread_local! {
    /// Whether this thread is computing the permissions of a key expression for Zenoh's cache:
    /// the decision lines that follow are evaluations for every kind of message, not refusals.
    static CACHING: std::cell::Cell<bool> = const { std::cell::Cell::new(false) };
}

impl Refusals {
    /// The refusal `text` reports, as `<what> on <key> from <zid> (<subject>)`, or `None`.
    ///
    /// Zenoh's lines: `<zid> on <subject> is [un]authorized to <what> on <key>` (a decision,
    /// made for a message or, after `caching permissions for`, for the cache of a key), and
    /// `Using cached result: <zid> is [un]authorized to <what> on <key>` (a message decided by
    /// the cache). Decisions teach which subject a zid is.
    fn refusal(&self, text: &str) -> Option<String> {
        if text.contains("caching permissions for") {
            CACHING.set(true);
            return None;
        }
        if let Some(rest) = text.strip_prefix("Using cached result: ") {
            CACHING.set(false);
            let (zid, what) = rest.split_once(" is unauthorized to ")?;
            let subjects = self.subjects.lock().unwrap_or_else(PoisonError::into_inner);
            let subject = subjects.get(zid).map_or("no subject", String::as_str);
            return Some(format!("{what} from {zid} ({subject})"));
        }
        let (who, decision) = text
            .split_once(" is unauthorized to ")
            .or_else(|| text.split_once(" is authorized to "))?;
        let (zid, subject) = who.split_once(" on ")?;
        {
            let mut subjects = self.subjects.lock().unwrap_or_else(PoisonError::into_inner);
            if subjects.len() >= MAX_SUBJECTS {
                subjects.clear();
            }
            subjects.insert(zid.to_owned(), subject.to_owned());
        }
        let refused = text.contains(" is unauthorized to ");
        (refused && !CACHING.get()).then(|| format!("{decision} from {zid} ({subject})"))
    }
}

/// The formatted `message` field of an event.
struct Message(String);

impl Visit for Message {
    fn record_debug(&mut self, field: &Field, value: &dyn std::fmt::Debug) {
        if field.name() == "message" {
            self.0 = format!("{value:?}");
        }
    }
}
