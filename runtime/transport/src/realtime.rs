//! The clock and scheduling of control-loop threads.
//!
//! A control loop runs on its own OS thread, not in an async task ([`crate::control_loop`]): it
//! sleeps to absolute deadlines ([`Deadlines`], `start + k T`, so the error does not accumulate),
//! takes what its subscribers have queued without waiting ([`crate::Subscriber::try_recv_into`])
//! and publishes with [`crate::LoopPublisher::put_now`]. [`promote_current_thread`] then gives
//! that thread a real-time priority, so that the transports' own threads cannot delay its
//! wake-up.

use std::time::{Duration, Instant};

use thread_priority::{
    NormalThreadSchedulePolicy, RealtimeThreadSchedulePolicy, ThreadPriority,
    ThreadPriorityOsValue, ThreadPriorityValue, ThreadSchedulePolicy,
    set_thread_priority_and_policy, thread_native_id,
};

/// Periodic deadlines for a loop thread. A loop that falls behind by more than a period loses the
/// deadlines it missed (counted) rather than running a burst of late cycles.
#[derive(Debug)]
pub struct Deadlines {
    period: Duration,
    next: Instant,
    missed: u64,
}

impl Deadlines {
    /// Deadlines every `period`, the first one period from now.
    pub fn new(period: Duration) -> Self {
        Deadlines {
            period,
            next: Instant::now() + period,
            missed: 0,
        }
    }

    /// Sleep until the next deadline; returns it.
    pub fn wait(&mut self) -> Instant {
        let now = Instant::now();
        if self.next > now {
            std::thread::sleep(self.next - now);
        } else if now - self.next > self.period {
            // far behind (suspended, overloaded): skip the lost deadlines
            let lost = ((now - self.next).as_secs_f64() / self.period.as_secs_f64()) as u32;
            self.missed += u64::from(lost);
            self.next += self.period * lost;
        }
        let deadline = self.next;
        self.next += self.period;
        deadline
    }

    /// The next deadline [`Deadlines::wait`] will sleep until.
    pub fn next(&self) -> Instant {
        self.next
    }

    /// Deadlines skipped because the loop was more than a period late.
    pub fn missed(&self) -> u64 {
        self.missed
    }
}

/// The priority of control-loop threads under `SCHED_FIFO` (1..=99; interrupt threads of a
/// PREEMPT_RT kernel sit at 50, so the loops go above them).
pub const LOOP_PRIORITY: u8 = 80;

/// The priority of a simulated servo bus served to another process (`tellegen sim-bus --pty`)
/// under `SCHED_FIFO`: it stands for the servos' firmware, which the host's load never delays,
/// so it goes above the loops that wait on it.
pub const SERVO_FIRMWARE_PRIORITY: u8 = 90;

/// Put the calling thread under `SCHED_FIFO` at `priority` and make its sleeps precise (Linux
/// timer slack 1 ns instead of 50 us). Needs `CAP_SYS_NICE` or root (or an `rtprio` limit); the
/// error says what failed, and the caller decides whether to run on without it.
pub fn promote_current_thread(priority: u8) -> Result<(), String> {
    precise_sleeps();
    let value = ThreadPriorityValue::try_from(priority)
        .map_err(|e| format!("real-time priority {priority}: {e}"))?;
    set_thread_priority_and_policy(
        thread_native_id(),
        ThreadPriority::Crossplatform(value),
        ThreadSchedulePolicy::Realtime(RealtimeThreadSchedulePolicy::Fifo),
    )
    .map_err(|e| format!("SCHED_FIFO at priority {priority}: {e:?}"))
}

/// Put the calling thread back under the normal scheduler (a thread started by a loop thread
/// inherits its `SCHED_FIFO`); a failure is logged.
pub fn demote_current_thread() {
    // static priority 0 and nice 0: what a thread starts with
    let normal = ThreadSchedulePolicy::Normal(NormalThreadSchedulePolicy::Other);
    let priority = ThreadPriority::Os(ThreadPriorityOsValue::default());
    if let Err(e) = set_thread_priority_and_policy(thread_native_id(), priority, normal) {
        tracing::warn!("cannot return a thread to normal scheduling: {e:?}");
    }
}

/// Sleep to deadlines to the microsecond on this thread (Linux timer slack 1 ns instead of
/// 50 us): a servo bus cycle waits on byte deadlines tens of microseconds apart.
pub fn precise_sleeps() {
    if let Err(e) = nix::sys::prctl::set_timerslack(1) {
        tracing::warn!("cannot set the timer slack: {e}");
    }
}

/// Set (by the launcher, for the processes it starts) when it has said already that real-time
/// scheduling is not permitted: they then log their own refusal at INFO, so that a set says it
/// once.
pub const REALTIME_REFUSED_ENV: &str = "TELLEGEN_REALTIME_REFUSED";

/// Whether this process may run threads under `SCHED_FIFO` at [`LOOP_PRIORITY`]: tried on a
/// thread of its own, which then ends (the caller's scheduling is untouched). The error is the
/// notice to show: what was refused and how to allow it.
pub fn realtime_permitted() -> Result<(), String> {
    std::thread::scope(|s| s.spawn(|| promote_current_thread(LOOP_PRIORITY)).join())
        .unwrap_or_else(|_| Err("the probe thread panicked".into()))
        .map_err(|e| refusal_notice(&e))
}

/// The one line a refusal of real-time scheduling gets: what, its effect, how to allow it.
fn refusal_notice(error: &str) -> String {
    format!(
        "real-time scheduling is not permitted ({error}): the control loops run at normal \
         priority and can be late on a busy host. To allow it, give the user an rtprio limit of \
         {SERVO_FIRMWARE_PRIORITY} (`USER - rtprio {SERVO_FIRMWARE_PRIORITY}` in \
         /etc/security/limits.conf, then log in again), or the binary the capability \
         (`setcap cap_sys_nice+ep $(command -v tellegen)`), or run as root"
    )
}

/// [`promote_current_thread`] to `priority` if one is given, with a warning (not an error) when
/// the system refuses: the loop then runs at normal priority (at INFO where the launcher said so
/// already, [`REALTIME_REFUSED_ENV`]). Precise sleeps either way.
pub fn promote_or_warn(priority: Option<u8>, what: &str) {
    let Some(p) = priority else {
        precise_sleeps();
        return;
    };
    match promote_current_thread(p) {
        Ok(()) => tracing::info!("{what}: real-time scheduling (SCHED_FIFO {p})"),
        Err(e) if std::env::var_os(REALTIME_REFUSED_ENV).is_some() => {
            tracing::info!("{what}: running without real-time scheduling: {e}")
        }
        Err(e) => tracing::warn!("{what}: {}", refusal_notice(&e)),
    }
}
