//! A request's work limit: one wall-clock deadline shared by every phase of the
//! request (model bounds, the verification run, a simulation) and the cancellation
//! flags that the edge sets when nobody waits for the answer any more (the client
//! went away, the request passed its deadline, the server is stopping).
//!
//! The long loops of gaintune (the bounds search, both integrators) ask
//! [`Phase::should_stop`] between units of work, so a cancelled request frees its
//! thread within one box or one step, and a phase never runs past the request's
//! deadline. A phase cut short says so in its result ([`Phase::cut_by_request`]):
//! a sound bound stays sound (only looser), a simulation ends `budget_exhausted`.
//!
//! [`WorkLimit::none`] (the CLI and the library's plain entry points) has no deadline
//! and is never cancelled: each phase then keeps only its own budget.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

/// A flag set once, from any thread, to ask work to stop. Clones share the flag.
/// Work polls it ([`Cancel::is_cancelled`]); the service's async code can also wait
/// for it ([`Cancel::cancelled`]).
#[derive(Debug, Clone, Default)]
pub struct Cancel(Arc<Flag>);

#[derive(Debug, Default)]
struct Flag {
    set: AtomicBool,
    /// Wakes whoever awaits [`Cancel::cancelled`] (no runtime needed to notify).
    waiters: tokio::sync::Notify,
}

impl Cancel {
    pub fn new() -> Self {
        Self::default()
    }
    /// Asks every holder of this flag to stop.
    pub fn cancel(&self) {
        self.0.set.store(true, Ordering::Release);
        self.0.waiters.notify_waiters();
    }
    pub fn is_cancelled(&self) -> bool {
        self.0.set.load(Ordering::Acquire)
    }
    /// Resolves once the flag is set (at once if it is already).
    pub async fn cancelled(&self) {
        loop {
            let notified = self.0.waiters.notified();
            let mut notified = std::pin::pin!(notified);
            // Registered before the check, so a `cancel` between the two is not lost.
            notified.as_mut().enable();
            if self.is_cancelled() {
                return;
            }
            notified.await;
        }
    }
}

/// Why work stopped early.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Cut {
    /// The request's own deadline ([`WorkLimit::within`]) passed.
    RequestLimit,
    /// A [`Cancel`] flag was set: nobody will read the answer.
    Cancelled,
}

/// The limit of one request: an optional deadline and any number of cancellation
/// flags, and a resource it may share with other requests (the service's cache of
/// model bounds, `robot::BoundsCache`, held by type so that this module names no
/// layer above it). Cheap to clone (the flags and the cache are shared).
#[derive(Debug, Clone, Default)]
pub struct WorkLimit {
    deadline: Option<Instant>,
    /// The duration the deadline was set from, for messages.
    limit: Option<Duration>,
    cancels: Vec<Cancel>,
    /// Where the request may find (and leave) results computed before: one shared
    /// cache, of the type its user asks for ([`WorkLimit::cache`]).
    cache: Option<SharedCache>,
    /// Who hears how far the work has got (the CLI's status line, the service's log).
    progress: Option<Arc<ProgressHook>>,
    /// Set when some phase stopped on a clock (its own budget or the request's
    /// deadline), shared by the clones: an answer computed without it set depends
    /// on no clock, and the service may keep it for the same request.
    clock_stopped: Arc<std::sync::atomic::AtomicBool>,
}

/// A cache shared by requests, of a type this module does not name.
#[derive(Clone)]
struct SharedCache(Arc<dyn std::any::Any + Send + Sync>);

impl std::fmt::Debug for SharedCache {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("SharedCache")
    }
}

/// How far a request's work has got: what a progress display or a log line shows.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Progress {
    /// Time since the progress hook was installed (the work's start).
    pub elapsed: Duration,
    /// Checks the work has made so far: boxes of a bounds search, integrator steps.
    pub checks: u64,
}

/// A progress sink called at most once per period, from the thread doing the work.
pub struct ProgressHook {
    sink: Box<dyn Fn(Progress) + Send + Sync>,
    started: Instant,
    period: Duration,
    /// Nanoseconds since `started` at which the next report is due.
    next_due: std::sync::atomic::AtomicU64,
    checks: std::sync::atomic::AtomicU64,
}

impl std::fmt::Debug for ProgressHook {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ProgressHook")
            .field("period", &self.period)
            .finish_non_exhaustive()
    }
}

impl ProgressHook {
    fn tick(&self) {
        use std::sync::atomic::Ordering::Relaxed;
        let checks = self.checks.fetch_add(1, Relaxed) + 1;
        let elapsed = self.started.elapsed();
        let now = u64::try_from(elapsed.as_nanos()).unwrap_or(u64::MAX);
        let due = self.next_due.load(Relaxed);
        let next = now.saturating_add(u64::try_from(self.period.as_nanos()).unwrap_or(u64::MAX));
        // One caller wins each period, so the sink is never called twice at once.
        if now >= due
            && self
                .next_due
                .compare_exchange(due, next, Relaxed, Relaxed)
                .is_ok()
        {
            (self.sink)(Progress { elapsed, checks });
        }
    }
}

/// Two limits are equal when they share deadline and flags (problems that carry a
/// limit compare by it).
impl PartialEq for WorkLimit {
    fn eq(&self, other: &Self) -> bool {
        self.deadline == other.deadline
            && self.limit == other.limit
            && self.cancels.len() == other.cancels.len()
            && self
                .cancels
                .iter()
                .zip(&other.cancels)
                .all(|(a, b)| Arc::ptr_eq(&a.0, &b.0))
            && match (&self.cache, &other.cache) {
                (Some(a), Some(b)) => Arc::ptr_eq(&a.0, &b.0),
                (None, None) => true,
                _ => false,
            }
            && match (&self.progress, &other.progress) {
                (Some(a), Some(b)) => Arc::ptr_eq(a, b),
                (None, None) => true,
                _ => false,
            }
    }
}

impl WorkLimit {
    /// No deadline, never cancelled.
    pub fn none() -> Self {
        Self::default()
    }

    /// Every phase of the request together ends within `limit` from now.
    pub fn within(limit: Duration) -> Self {
        Self {
            deadline: Instant::now().checked_add(limit),
            limit: Some(limit),
            cancels: Vec::new(),
            cache: None,
            progress: None,
            clock_stopped: Arc::default(),
        }
    }

    /// The same limit, reporting progress to `sink` every `period` (the first
    /// report after one period): from the thread doing the work, between its checks,
    /// so a sink must be quick (print a line, log an event).
    pub fn with_progress(
        mut self,
        period: Duration,
        sink: impl Fn(Progress) + Send + Sync + 'static,
    ) -> Self {
        self.progress = Some(Arc::new(ProgressHook {
            sink: Box::new(sink),
            started: Instant::now(),
            period,
            next_due: std::sync::atomic::AtomicU64::new(
                u64::try_from(period.as_nanos()).unwrap_or(u64::MAX),
            ),
            checks: std::sync::atomic::AtomicU64::new(0),
        }));
        self
    }

    /// The same limit, with a cache the request may use (the service's cache of
    /// model bounds, keyed by model hash and search settings).
    pub fn with_cache<T: std::any::Any + Send + Sync>(mut self, cache: Arc<T>) -> Self {
        self.cache = Some(SharedCache(cache));
        self
    }

    /// The request's cache, if it has one of type `T`.
    pub fn cache<T: std::any::Any + Send + Sync>(&self) -> Option<&T> {
        self.cache.as_ref().and_then(|c| c.0.downcast_ref::<T>())
    }

    /// The same limit, also stopped by `flag`.
    pub fn cancelled_by(mut self, flag: Cancel) -> Self {
        self.cancels.push(flag);
        self
    }

    /// The duration of the request's deadline, if it has one.
    pub fn limit(&self) -> Option<Duration> {
        self.limit
    }

    pub fn is_cancelled(&self) -> bool {
        self.cancels.iter().any(Cancel::is_cancelled)
    }

    /// Whether a phase of this request (or of a clone of its limit) has stopped on a
    /// clock so far: a bounds search's time limit, a simulation's time budget, the
    /// request's deadline. Budgets counted in boxes or steps are no clock.
    pub fn clock_stopped(&self) -> bool {
        self.clock_stopped
            .load(std::sync::atomic::Ordering::Relaxed)
    }

    /// Records that a clock shaped this request's work (a phase stopped on time, or a
    /// cached result a clock had cut was used).
    pub fn note_clock_stop(&self) {
        self.clock_stopped
            .store(true, std::sync::atomic::Ordering::Relaxed);
    }

    /// Time left before the request's deadline (None: no deadline).
    pub fn remaining(&self) -> Option<Duration> {
        self.deadline
            .map(|d| d.saturating_duration_since(Instant::now()))
    }

    /// A phase that may use `budget` (its own setting), cut at the request's deadline.
    pub fn phase(&self, budget: Duration) -> Phase<'_> {
        self.phase_share(budget, 1.0)
    }

    /// A phase that may use `budget`, and at most `share` (0 < share ≤ 1) of the
    /// time left to the request, leaving the rest to the phases after it (tune's
    /// verification runs after its bounds).
    pub fn phase_share(&self, budget: Duration, share: f64) -> Phase<'_> {
        let now = Instant::now();
        let own = now.checked_add(budget);
        let request = self.remaining().and_then(|left| {
            let share = if share.is_finite() {
                share.clamp(0.0, 1.0)
            } else {
                1.0
            };
            now.checked_add(left.mul_f64(share))
        });
        let (at, by_request) = match (own, request) {
            (Some(o), Some(r)) if r < o => (Some(r), true),
            (None, Some(r)) => (Some(r), true),
            (o, _) => (o, false),
        };
        Phase {
            at,
            by_request,
            limit: self,
        }
    }
}

/// One phase's stopping rule: its deadline (the earlier of its own budget and the
/// request's) and the request's cancellation flags.
#[derive(Debug, Clone, Copy)]
pub struct Phase<'a> {
    at: Option<Instant>,
    /// Whether `at` is the request's deadline rather than the phase's own budget.
    by_request: bool,
    limit: &'a WorkLimit,
}

impl Phase<'_> {
    /// Whether the phase must stop now (deadline passed or cancelled).
    pub fn should_stop(&self) -> bool {
        if let Some(hook) = &self.limit.progress {
            hook.tick();
        }
        if self.limit.is_cancelled() {
            return true;
        }
        let late = self.at.is_some_and(|d| Instant::now() >= d);
        if late {
            self.limit.note_clock_stop();
        }
        late
    }

    /// Whether the request was cancelled (no clock read: the cheap half of
    /// [`Phase::should_stop`], for loops that read the clock only now and then).
    pub fn is_cancelled(&self) -> bool {
        self.limit.is_cancelled()
    }

    /// The phase's deadline, if any.
    pub fn deadline(&self) -> Option<Instant> {
        self.at
    }

    /// Once the phase has stopped early: whether the request (its deadline or a
    /// cancellation) cut it, rather than the phase's own budget.
    pub fn cut_by_request(&self) -> Option<Cut> {
        if self.limit.is_cancelled() {
            Some(Cut::Cancelled)
        } else if self.by_request && self.at.is_some_and(|d| Instant::now() >= d) {
            Some(Cut::RequestLimit)
        } else {
            None
        }
    }

    /// A part of this phase: `1/parts` of the time left to its deadline (the same
    /// flags; a cut of the part is a cut of the request when the phase's was).
    pub fn split(&self, parts: u32) -> Self {
        let now = Instant::now();
        let at = self
            .at
            .map(|d| now + d.saturating_duration_since(now) / parts.max(1));
        Self { at, ..*self }
    }

    /// Whether the phase's own budget (not the request's deadline, not a cancel)
    /// has run out: what a machine's speed decides.
    pub fn own_budget_ran_out(&self) -> bool {
        !self.by_request && self.at.is_some_and(|d| Instant::now() >= d)
    }

    /// Whether the phase's deadline is the request's (so running out is a cut).
    pub fn bound_by_request(&self) -> bool {
        self.by_request
    }

    /// The note for a cut `cut` of this phase's request.
    pub fn note_for(&self, cut: Cut) -> String {
        match cut {
            Cut::Cancelled => "the request was cancelled".to_string(),
            Cut::RequestLimit => format!(
                "the request's work-time limit ({} s, the server's --work-time-limit) ran out",
                self.limit.limit.map_or(0.0, |d| d.as_secs_f64())
            ),
        }
    }

    /// A sentence for a report when the request cut the phase, e.g. "the request's
    /// work-time limit (5 s) ran out".
    pub fn cut_note(&self) -> Option<String> {
        self.cut_by_request().map(|cut| self.note_for(cut))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn progress_is_reported_once_per_period_with_the_checks_made() {
        let seen = Arc::new(std::sync::Mutex::new(Vec::new()));
        let sink = seen.clone();
        let limit = WorkLimit::none().with_progress(Duration::from_millis(20), move |p| {
            sink.lock().expect("lock").push(p)
        });
        let phase = limit.phase(Duration::from_secs(60));
        let start = Instant::now();
        while start.elapsed() < Duration::from_millis(70) {
            assert!(!phase.should_stop());
        }
        let seen = seen.lock().expect("lock");
        // 70 ms at one report per 20 ms: 3 reports (none before the first period).
        assert!((1..=4).contains(&seen.len()), "{seen:?}");
        assert!(seen.windows(2).all(|w| w[0].checks < w[1].checks));
        assert!(seen[0].elapsed >= Duration::from_millis(20));
    }

    #[test]
    fn no_limit_never_stops_a_phase_without_a_budget_of_its_own() {
        let limit = WorkLimit::none();
        let phase = limit.phase(Duration::from_secs(3600));
        assert!(!phase.should_stop());
        assert_eq!(phase.cut_by_request(), None);
    }

    #[test]
    fn the_request_deadline_cuts_a_longer_phase_and_says_so() {
        let limit = WorkLimit::within(Duration::from_millis(20));
        let phase = limit.phase(Duration::from_secs(60));
        assert!(!phase.should_stop());
        std::thread::sleep(Duration::from_millis(30));
        assert!(phase.should_stop());
        assert_eq!(phase.cut_by_request(), Some(Cut::RequestLimit));
        assert!(phase.cut_note().is_some_and(|n| n.contains("0.02 s")));
    }

    #[test]
    fn a_phase_budget_shorter_than_the_request_is_not_a_cut() {
        let limit = WorkLimit::within(Duration::from_secs(60));
        let phase = limit.phase(Duration::from_millis(5));
        std::thread::sleep(Duration::from_millis(10));
        assert!(phase.should_stop());
        assert_eq!(phase.cut_by_request(), None);
    }

    #[test]
    fn a_share_leaves_time_for_later_phases() {
        let limit = WorkLimit::within(Duration::from_secs(10));
        let phase = limit.phase_share(Duration::from_secs(60), 0.5);
        let left = phase
            .deadline()
            .map(|d| d.saturating_duration_since(Instant::now()))
            .unwrap_or_default();
        assert!(left <= Duration::from_secs(5) && left > Duration::from_secs(4));
    }

    #[test]
    fn awaiting_a_cancel_resolves_when_it_is_set_and_at_once_after() {
        let runtime = tokio::runtime::Builder::new_current_thread()
            .enable_time()
            .build()
            .expect("runtime");
        let flag = Cancel::new();
        let setter = flag.clone();
        runtime.block_on(async {
            let waiting = flag.cancelled();
            let set = async {
                tokio::time::sleep(Duration::from_millis(10)).await;
                setter.cancel();
            };
            let ((), ()) = tokio::join!(waiting, set);
            // Already set: resolves at once.
            tokio::time::timeout(Duration::from_secs(5), flag.cancelled())
                .await
                .expect("resolves at once");
        });
    }

    #[test]
    fn cancelling_any_flag_stops_every_phase() {
        let request = Cancel::new();
        let server = Cancel::new();
        let limit = WorkLimit::none()
            .cancelled_by(request.clone())
            .cancelled_by(server.clone());
        let phase = limit.phase(Duration::from_secs(60));
        assert!(!phase.should_stop());
        server.cancel();
        assert!(phase.should_stop());
        assert_eq!(phase.cut_by_request(), Some(Cut::Cancelled));
    }
}

/// A bounded map from keys to values kept in memory for later requests, least
/// recently used out first (the service's bounds cache and answer cache). A poisoned
/// lock only means another request panicked mid-update of a plain list: its
/// contents are still whole entries, so it is used as it is.
#[derive(Debug)]
pub struct Lru<V> {
    capacity: usize,
    entries: std::sync::Mutex<std::collections::VecDeque<(String, V)>>,
    hits: std::sync::atomic::AtomicU64,
    misses: std::sync::atomic::AtomicU64,
}

impl<V: Clone> Lru<V> {
    /// At most `capacity` entries (0 keeps none).
    pub fn new(capacity: usize) -> Self {
        Self {
            capacity,
            entries: std::sync::Mutex::new(std::collections::VecDeque::new()),
            hits: std::sync::atomic::AtomicU64::new(0),
            misses: std::sync::atomic::AtomicU64::new(0),
        }
    }

    /// The entry of `key` that `usable` accepts (counted as a hit, and now the most
    /// recently used), or `None` (a miss).
    pub fn get_if(&self, key: &str, usable: impl Fn(&V) -> bool) -> Option<V> {
        use std::sync::atomic::Ordering;
        let mut entries = self.entries.lock().unwrap_or_else(|e| e.into_inner());
        match entries.iter().position(|(k, v)| k == key && usable(v)) {
            Some(i) => {
                let entry = entries.remove(i)?;
                let value = entry.1.clone();
                entries.push_back(entry);
                self.hits.fetch_add(1, Ordering::Relaxed);
                Some(value)
            }
            None => {
                self.misses.fetch_add(1, Ordering::Relaxed);
                None
            }
        }
    }

    /// Keeps `value` under `key` (replacing an entry of that key), dropping the least
    /// recently used entries beyond the capacity.
    pub fn insert(&self, key: String, value: V) {
        if self.capacity == 0 {
            return;
        }
        let mut entries = self.entries.lock().unwrap_or_else(|e| e.into_inner());
        entries.retain(|(k, _)| *k != key);
        while entries.len() >= self.capacity {
            entries.pop_front();
        }
        entries.push_back((key, value));
    }

    /// What `read` makes of the entries held now (oldest first).
    pub fn read<T>(&self, read: impl FnOnce(&std::collections::VecDeque<(String, V)>) -> T) -> T {
        let entries = self.entries.lock().unwrap_or_else(|e| e.into_inner());
        read(&entries)
    }

    /// Lookups answered so far.
    pub fn hits(&self) -> u64 {
        self.hits.load(std::sync::atomic::Ordering::Relaxed)
    }

    /// Lookups that found nothing usable.
    pub fn misses(&self) -> u64 {
        self.misses.load(std::sync::atomic::Ordering::Relaxed)
    }

    /// Entries held now.
    pub fn len(&self) -> usize {
        self.read(std::collections::VecDeque::len)
    }

    /// No entry held.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// Identical work in flight at once (issue #28, item 3): the first request of a key
/// leads (computes), and the others that arrive while it runs wait for it instead
/// of computing the same answer beside it. A leader that finishes hands its answer
/// to those waiting ([`Lead::finish`]): the answer of the one run of the request
/// they all made, whatever clock shaped it (it says so itself, `clock_cut`); the
/// answer cache's rules, which only keep what no clock touched, are for later
/// repeats. A leader dropped without finishing (failed, cancelled: its client went
/// away) hands nothing, and its waiters compute their own; a waiter also stops
/// waiting when its own `give_up` says so (its client went away, its deadline
/// passed).
#[derive(Debug)]
pub struct InFlight<V> {
    running: std::sync::Mutex<std::collections::HashMap<String, Arc<Slot<V>>>>,
    /// Woken whenever a leader ends.
    ended: std::sync::Condvar,
}

#[derive(Debug)]
struct Slot<V> {
    /// The leader ended (with or without an answer).
    ended: AtomicBool,
    answer: std::sync::Mutex<Option<V>>,
}

/// What [`InFlight::join`] gives a request.
#[derive(Debug)]
pub enum Joined<'a, V> {
    /// No one computes this key: the caller does, and finishes (or drops) the lead.
    Lead(Lead<'a, V>),
    /// The answer of the identical request that was in flight.
    Shared(V),
    /// Its leader ended without an answer, or the caller gave up waiting.
    Alone,
}

/// The leadership of one key in an [`InFlight`]; dropping it ends the lead.
#[derive(Debug)]
pub struct Lead<'a, V> {
    flights: &'a InFlight<V>,
    key: String,
    mine: Arc<Slot<V>>,
}

/// How long a waiter sleeps between looks at its `give_up`.
const IN_FLIGHT_POLL: Duration = Duration::from_millis(50);

impl<V: Clone> Default for InFlight<V> {
    fn default() -> Self {
        Self {
            running: std::sync::Mutex::new(std::collections::HashMap::new()),
            ended: std::sync::Condvar::new(),
        }
    }
}

impl<V: Clone> InFlight<V> {
    pub fn new() -> Self {
        Self::default()
    }

    /// Leads `key` when no one does, or waits until its leader ends (then its
    /// answer, if it finished) or `give_up()`. Blocking: for the blocking pool, not
    /// an async task.
    pub fn join(&self, key: &str, give_up: impl Fn() -> bool) -> Joined<'_, V> {
        let mut running = self.running.lock().unwrap_or_else(|e| e.into_inner());
        let Some(leader) = running.get(key).cloned() else {
            let mine = Arc::new(Slot {
                ended: AtomicBool::new(false),
                answer: std::sync::Mutex::new(None),
            });
            running.insert(key.to_string(), Arc::clone(&mine));
            return Joined::Lead(Lead {
                flights: self,
                key: key.to_string(),
                mine,
            });
        };
        while !leader.ended.load(Ordering::Acquire) {
            if give_up() {
                return Joined::Alone;
            }
            running = self
                .ended
                .wait_timeout(running, IN_FLIGHT_POLL)
                .unwrap_or_else(|e| e.into_inner())
                .0;
        }
        drop(running);
        let answer = leader
            .answer
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .clone();
        answer.map_or(Joined::Alone, Joined::Shared)
    }

    /// Nothing is being computed.
    pub fn is_empty(&self) -> bool {
        self.running
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .is_empty()
    }
}

impl<V> Lead<'_, V> {
    /// Ends the lead with `answer`, for those waiting.
    pub fn finish(self, answer: V) {
        *self.mine.answer.lock().unwrap_or_else(|e| e.into_inner()) = Some(answer);
    }
}

impl<V> Drop for Lead<'_, V> {
    fn drop(&mut self) {
        let mut running = self
            .flights
            .running
            .lock()
            .unwrap_or_else(|e| e.into_inner());
        self.mine.ended.store(true, Ordering::Release);
        if running
            .get(&self.key)
            .is_some_and(|f| Arc::ptr_eq(f, &self.mine))
        {
            running.remove(&self.key);
        }
        drop(running);
        self.flights.ended.notify_all();
    }
}

#[cfg(test)]
mod in_flight_tests {
    use super::*;

    /// A second request of the same key waits for the first's lead and gets its
    /// answer; a request of another key does not wait; a lead dropped without an
    /// answer leaves its waiter alone, and a waiter gives up when told to.
    #[test]
    fn a_key_in_flight_makes_the_next_request_wait_for_its_answer() {
        let flights: Arc<InFlight<u32>> = Arc::new(InFlight::new());
        let Joined::Lead(lead) = flights.join("a", || false) else {
            panic!("the first leads");
        };
        assert!(
            matches!(flights.join("b", || false), Joined::Lead(_)),
            "another key leads at once"
        );
        let waiter = {
            let flights = Arc::clone(&flights);
            // Timed from before the spawn: a thread started late on a loaded machine
            // would otherwise time less than the 300 ms it was made to wait (a
            // flake seen under a parallel `cargo test` on 2 cores).
            let started = Instant::now();
            std::thread::spawn(move || {
                let got = match flights.join("a", || false) {
                    Joined::Shared(v) => Some(v),
                    _ => None,
                };
                (got, started.elapsed())
            })
        };
        std::thread::sleep(Duration::from_millis(300));
        assert!(
            !waiter.is_finished(),
            "the second request waits while the first runs"
        );
        lead.finish(7);
        let (got, waited) = waiter.join().expect("the waiter ends");
        assert_eq!(got, Some(7), "it got the first's answer");
        assert!(waited >= Duration::from_millis(300), "{waited:?}");
        assert!(flights.is_empty());
        // A lead dropped without an answer (cancelled): the waiter is alone.
        let Joined::Lead(lead) = flights.join("c", || false) else {
            panic!("leads");
        };
        let waiter = {
            let flights = Arc::clone(&flights);
            std::thread::spawn(move || matches!(flights.join("c", || false), Joined::Alone))
        };
        std::thread::sleep(Duration::from_millis(100));
        drop(lead);
        assert!(waiter.join().expect("ends"));
        // A waiter whose client is gone stops waiting.
        let _lead = flights.join("d", || false);
        assert!(matches!(flights.join("d", || true), Joined::Alone));
    }
}
